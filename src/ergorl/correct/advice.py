"""The corrections in plain words, from the policy's residuals and the REBA cues.

For each anatomical motion of :data:`ergorl.sim.tables.ANATOMICAL_MOTIONS` (one per hinge: trunk
flexion, side bend and twist, neck flexion, shoulder flexion and abduction, elbow, hip flexion and
abduction, knee, ankle) the applied residual is read in the motion's direction
(:func:`ergorl.sim.tables.motion_hinges`: the hinge's sign, both sides averaged; for the
direction-free side bend and twist, towards more bend or twist of the demonstration), in degrees,
smoothed over 0.3 s. A span is where that signal keeps one sign beyond the threshold for at least
0.3 s (gaps under 0.2 s bridged), trimmed to the frames whose unsmoothed residual passes it; its
amount is the median residual there. Overlapping spans of several motions become one line, with the
peak L5/S1 compression of the original and the corrected motion in it and the REBA cues (the
risk features' per-frame trunk, neck, knee and upper-arm angles) that changed by 5 deg or more.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ergorl.rates import CONTROL_DT_S, CONTROL_FPS
from ergorl.risk.features import FEATURE_NAMES
from ergorl.sim.tables import JOINT_NAMES, motion_hinges

DEFAULT_THRESHOLD_DEG = 2.0
SMOOTH_S = 0.3
MIN_SPAN_S = 0.3
MAX_GAP_S = 0.2
CUE_CHANGE_DEG = 5.0
# motion -> (phrase for more of it, phrase for less of it); {d}: the amount in degrees
PHRASES: dict[str, tuple[str, str]] = {
    "trunk_flexion": ("lean the trunk about {d} deg further forward", "keep the trunk about {d} deg more upright"),
    "trunk_lateral": ("bend sideways about {d} deg more", "bend sideways about {d} deg less"),
    "trunk_rotation": ("twist the trunk about {d} deg more", "twist the trunk about {d} deg less"),
    "neck_flexion": ("tilt the head about {d} deg further forward", "keep the head about {d} deg more upright"),
    "shoulder_flexion": ("raise the arms about {d} deg more to the front", "keep the arms about {d} deg lower in front"),
    "shoulder_abduction": ("lift the arms about {d} deg further out to the side",
                           "keep the arms about {d} deg closer to the body"),
    "elbow_flexion": ("bend the elbows about {d} deg more", "straighten the elbows about {d} deg"),
    "hip_flexion": ("bend at the hips about {d} deg more", "bend at the hips about {d} deg less"),
    "hip_abduction": ("set the legs about {d} deg wider apart", "keep the legs about {d} deg closer together"),
    "knee_flexion": ("bend the knees about {d} deg more", "bend the knees about {d} deg less"),
    "ankle_dorsiflexion": ("let the shins tilt about {d} deg further over the feet",
                           "keep the shins about {d} deg more upright over the feet"),
}
CUES: dict[str, str] = {"trunk_flexion": "trunk flexion", "trunk_twist": "trunk twist", "neck_flexion": "neck flexion",
                        "knee_flexion": "knee flexion", "right_upper_arm_flexion": "right upper-arm elevation",
                        "left_upper_arm_flexion": "left upper-arm elevation"}
ACTIVITY: dict[str, str] = {"stoop_bend": "while bending and lifting", "crouch": "while crouching",
                            "reach": "while reaching", "overhead": "while working overhead",
                            "turning_locomotion": "while walking and turning"}
_HINGE = {name: i for i, name in enumerate(JOINT_NAMES)}
_CUE_COLUMN = {cue: FEATURE_NAMES.index(f"{cue}_last") for cue in CUES}


@dataclass(frozen=True)
class ClipSteps:
    """What the advice reads of one clip: per executed step of the corrected episode (step t is
    the transition into clip frame t + 1) and the original's steps beside it."""

    start_s: float  # the clip's start in the corrected recording
    residual: np.ndarray  # (n, 28) applied residual, rad
    reference_hinges: np.ndarray  # (n, 28) the demonstration's hinge angles at each step's target frame
    l5s1_n: np.ndarray  # (n,) corrected
    original_l5s1_n: np.ndarray  # (m,) original
    features: np.ndarray  # (n, F) corrected window features
    original_features: np.ndarray  # (m, F)


@dataclass(frozen=True)
class Span:
    """One motion's correction over a time span (seconds in the recording)."""

    motion: str
    start_s: float
    end_s: float
    amount_deg: float  # > 0: more of the motion, < 0: less
    clip: int
    first_step: int
    last_step: int  # inclusive

    def phrase(self) -> str:
        more, less = PHRASES[self.motion]
        return (more if self.amount_deg > 0 else less).format(d=_rounded(abs(self.amount_deg)))


def _rounded(deg: float) -> str:
    """An amount as people say it: tenths below 2 deg, whole degrees below 10, fives above."""
    if deg < 2:
        return f"{deg:.1f}"
    return str(int(round(deg)) if deg < 10 else int(5 * round(deg / 5)))


def motion_signal(motion: str, residual: np.ndarray, reference_hinges: np.ndarray) -> np.ndarray:
    """The residual (n,) in degrees in the direction of ``motion`` (module docstring)."""
    parts = []
    for hinge, sign in motion_hinges(motion):
        j = _HINGE[hinge]
        direction = sign if sign != 0 else np.sign(reference_hinges[:, j])
        parts.append(direction * residual[:, j])
    return np.degrees(np.mean(parts, axis=0))


def _smooth(x: np.ndarray, frames: int) -> np.ndarray:
    if len(x) < frames or frames < 2:
        return x
    kernel = np.ones(frames) / frames
    padded = np.pad(x, (frames // 2, frames - 1 - frames // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def signal_spans(signal: np.ndarray, threshold: float, min_steps: int, max_gap: int) -> list[tuple[int, int]]:
    """Inclusive (first, last) step ranges where ``signal`` keeps one sign beyond ``threshold``
    for at least ``min_steps`` (gaps of at most ``max_gap`` steps bridged)."""
    spans: list[tuple[int, int]] = []
    for sign in (1.0, -1.0):
        active = np.flatnonzero(sign * signal >= threshold)
        if not len(active):
            continue
        breaks = np.flatnonzero(np.diff(active) > max_gap + 1)
        starts = np.r_[active[0], active[breaks + 1]]
        ends = np.r_[active[breaks], active[-1]]
        spans += [(int(a), int(b)) for a, b in zip(starts, ends) if b - a + 1 >= min_steps]
    return sorted(spans)


def clip_spans(steps: ClipSteps, clip: int, threshold_deg: float) -> list[Span]:
    """Every motion's spans in one clip."""
    smooth = max(1, int(round(SMOOTH_S * CONTROL_FPS)))
    out = []
    for motion in PHRASES:
        raw = motion_signal(motion, steps.residual, steps.reference_hinges)
        signal = _smooth(raw, smooth)
        for a, b in signal_spans(signal, threshold_deg, int(round(MIN_SPAN_S * CONTROL_FPS)),
                                 int(round(MAX_GAP_S * CONTROL_FPS))):
            sign = np.sign(signal[a])
            inside = np.flatnonzero(sign * raw[a:b + 1] >= threshold_deg)  # trim the smoothing's blur
            if len(inside):
                a, b = a + int(inside[0]), a + int(inside[-1])
            out.append(Span(motion, steps.start_s + (a + 1) * CONTROL_DT_S, steps.start_s + (b + 1) * CONTROL_DT_S,
                            float(np.median(raw[a:b + 1])), clip, a, b))
    return out


def group_spans(spans: Sequence[Span]) -> list[list[Span]]:
    """Spans of one clip that overlap in time, grouped (each group one line of advice)."""
    groups: list[list[Span]] = []
    for span in sorted(spans, key=lambda s: (s.clip, s.start_s)):
        if groups and groups[-1][0].clip == span.clip and span.start_s <= max(s.end_s for s in groups[-1]):
            groups[-1].append(span)
        else:
            groups.append([span])
    return groups


def _peak(values: np.ndarray, a: int, b: int) -> float:
    window = values[a:b + 1]
    window = window[np.isfinite(window)]
    return float(window.max()) if len(window) else float("nan")


def advice_line(group: Sequence[Span], steps: ClipSteps, category: str) -> str:
    """One line: the time span, the corrections, L5/S1 and the REBA cues that changed."""
    a, b = min(s.first_step for s in group), max(s.last_step for s in group)
    start, end = min(s.start_s for s in group), max(s.end_s for s in group)
    ordered = sorted(group, key=lambda s: -abs(s.amount_deg))
    actions = [s.phrase() for s in ordered]
    text = ", ".join(actions[:-1]) + (" and " if len(actions) > 1 else "") + actions[-1]
    line = f"**{start:.1f}-{end:.1f} s**: {text} {ACTIVITY.get(category, '')}".rstrip()
    original, corrected = _peak(steps.original_l5s1_n, a, b), _peak(steps.l5s1_n, a, b)
    if np.isfinite(original) and np.isfinite(corrected):
        if round(original / 100) == round(corrected / 100):
            line += f"; peak L5/S1 stays at {corrected / 1000:.1f} kN"
        else:
            verb = "falls" if corrected < original else "rises"
            line += f"; peak L5/S1 {verb} from {original / 1000:.1f} to {corrected / 1000:.1f} kN"
    cues = []
    m = min(b + 1, len(steps.original_features))
    for cue, label in CUES.items():
        if m <= a:
            break
        before = float(np.nanmean(steps.original_features[a:m, _CUE_COLUMN[cue]]))
        after = float(np.nanmean(steps.features[a:m, _CUE_COLUMN[cue]]))
        if np.isfinite(before) and np.isfinite(after) and abs(after - before) >= CUE_CHANGE_DEG:
            cues.append(f"{label} {before:.0f} -> {after:.0f} deg")
    if cues:
        line += f" (REBA cues: {', '.join(cues)})"
    return line + "."


def largest_residual(clips: Sequence[ClipSteps]) -> tuple[str, float]:
    """The motion with the largest mean |residual| (deg) over all clips, and that value."""
    best, value = "", 0.0
    for motion in PHRASES:
        parts = [np.abs(motion_signal(motion, c.residual, c.reference_hinges)) for c in clips if len(c.residual)]
        mean = float(np.concatenate(parts).mean()) if parts else 0.0
        if mean >= value:
            best, value = motion, mean
    return best, value


def advice_lines(clips: Sequence[ClipSteps], category: str, threshold_deg: float = DEFAULT_THRESHOLD_DEG) -> list[str]:
    """The lines of advice for all clips (empty when no motion's correction passes the threshold)."""
    spans = [s for k, c in enumerate(clips) for s in clip_spans(c, k, threshold_deg)]
    return [advice_line(group, clips[group[0].clip], category) for group in group_spans(spans)]
