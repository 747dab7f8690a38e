"""Phase schedules: labelled phases whose posture channels move with minimum jerk.

Holds the action vocabulary of the labelled segments, :class:`MotionSegment` (a labelled time
span), :class:`Phase` / :class:`Schedule` (consecutive phases and the channel tracks they
define), and the helpers that fill a sequence with repeated cycles of phases.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ergorl.embedded.profiles import Keyframes

ACTION_VOCABULARY: tuple[str, ...] = (
    "stand", "bend", "pick_up", "straighten", "squat", "crouch", "reach_forward", "reach_overhead",
    "overhead_work", "walk", "turn", "crouch_walk", "wave", "jump", "land", "sit_down", "stand_up", "floor_work",
)


MIN_CYCLE_SPEEDUP = 0.4  # a first cycle may be compressed to this fraction of its duration to fit
MAX_HOLD_STRETCH = 3.0  # holds may last up to this many times their planned duration to fill a sequence
INITIAL_STAND_S = (1.0, 1.6)  # quiet standing before the activity (uniform range)
FINAL_STAND_S = 1.0  # at least this much quiet standing after it


@dataclass(frozen=True)
class MotionSegment:
    """A labelled phase [start_t, end_t) in seconds."""

    start_t: float
    end_t: float
    action: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_t", float(self.start_t))
        object.__setattr__(self, "end_t", float(self.end_t))


@dataclass(frozen=True)
class Phase:
    """A labelled phase; ``pose`` holds the channel values reached at its end.

    A ``stretchable`` phase (a hold: grasping, working, waving) may be lengthened to fill a
    sequence rather than padding its end with quiet standing.
    """

    action: str
    duration: float
    pose: Mapping[str, object] = field(default_factory=dict)
    stretchable: bool = False


class Schedule:
    """Consecutive phases; each channel moves with minimum jerk to the value its phase sets.

    A *gated* channel (e.g. a hand target gated by the hand's task weight) only matters while
    its gate is open: wherever the gate is shut at a phase boundary it already holds the value
    it will have when the gate next opens, so it never moves while it matters without a phase
    asking for it.
    """

    def __init__(self, initial: Mapping[str, object], gated: Mapping[str, str] | None = None) -> None:
        self.initial = {k: np.asarray(v, dtype=float) for k, v in initial.items()}
        self.gated = dict(gated or {})
        self.phases: list[Phase] = []

    @property
    def end(self) -> float:
        """End time (s) of the last phase."""
        return float(sum(p.duration for p in self.phases))

    def add(self, action: str, duration: float, **pose: object) -> None:
        """Append a phase ``action`` of ``duration`` s reaching the channel values ``pose``."""
        self.append(Phase(action, float(duration), pose))

    def append(self, phase: Phase) -> None:
        """Append ``phase`` (its action must be in ACTION_VOCABULARY and its duration positive)."""
        if phase.action not in ACTION_VOCABULARY:
            raise ValueError(f"unknown action {phase.action!r}")
        if not phase.duration > 0.0:
            raise ValueError(f"phase {phase.action!r} needs a positive duration, got {phase.duration}")
        self.phases.append(phase)

    def extend(self, phases: Sequence[Phase]) -> None:
        """Append several phases."""
        for phase in phases:
            self.append(phase)

    def stretch(self, extra: float) -> float:
        """Lengthen the stretchable phases by up to ``extra`` seconds in all; returns the time added."""
        stretchable = [i for i, p in enumerate(self.phases) if p.stretchable]
        capacity = sum((MAX_HOLD_STRETCH - 1.0) * self.phases[i].duration for i in stretchable)
        if capacity <= 0.0 or extra <= 0.0:
            return 0.0
        factor = min(extra / capacity, 1.0) * (MAX_HOLD_STRETCH - 1.0)
        for i in stretchable:
            self.phases[i] = dataclasses.replace(self.phases[i], duration=self.phases[i].duration * (1.0 + factor))
        return min(extra, capacity)

    def phase_bounds(self) -> np.ndarray:
        """Phase boundary times (K + 1,), from 0 to :attr:`end`."""
        return np.concatenate([[0.0], np.cumsum([p.duration for p in self.phases])])

    def _values(self, name: str) -> np.ndarray:
        values = [self.initial[name]]
        for phase in self.phases:
            values.append(np.asarray(phase.pose.get(name, values[-1]), dtype=float))
        return np.stack(values)

    def track(self, name: str) -> Keyframes:
        """The keyframe track of channel ``name`` (gated channels held while their gate is shut)."""
        values = self._values(name)
        if name in self.gated:
            shut = self._values(self.gated[name]) == 0.0  # (K, ...) per gated component
            upcoming = values[-1].copy()
            for i in range(len(values) - 1, -1, -1):
                values[i] = np.where(shut[i][..., None], upcoming, values[i])
                upcoming = values[i]
        return Keyframes(self.phase_bounds(), values)

    def evaluate(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Every channel evaluated at times ``t``."""
        return {name: self.track(name)(t) for name in self.initial}

    def segments(self) -> list[MotionSegment]:
        """The labelled segments of the phases, consecutive equal actions merged."""
        bounds = self.phase_bounds()
        return merge_segments([MotionSegment(float(bounds[i]), float(bounds[i + 1]), p.action)
                                for i, p in enumerate(self.phases)])


def merge_segments(segments: Sequence[MotionSegment]) -> list[MotionSegment]:
    """Merge consecutive segments with the same action."""
    merged: list[MotionSegment] = []
    for seg in segments:
        if merged and merged[-1].action == seg.action:
            merged[-1] = MotionSegment(merged[-1].start_t, seg.end_t, seg.action)
        else:
            merged.append(seg)
    return merged


def fill_with_cycles(schedule: Schedule, make_cycle: Callable[[], list[Phase]], total: float,
                      final_stand: float) -> int:
    """Append cycles while they fit, then a final stand up to ``total``; returns the cycle count.

    The first cycle is time-compressed if needed (a sequence always holds one cycle); time
    left over lengthens the holds of the cycles before it pads the final stand.
    """
    cycles = 0
    while True:
        phases = make_cycle()
        room = total - schedule.end - final_stand
        length = sum(p.duration for p in phases)
        if length > room:
            if cycles > 0:
                break
            if room < MIN_CYCLE_SPEEDUP * length:
                raise ValueError(f"duration too short for one cycle ({length:.1f} s needed)")
            phases = [dataclasses.replace(p, duration=p.duration * room / length) for p in phases]
        schedule.extend(phases)
        cycles += 1
    schedule.stretch(total - schedule.end - final_stand)
    schedule.add("stand", total - schedule.end)
    return cycles


def jitter(rng: np.random.Generator, base: float, tempo: float, spread: float = 0.15) -> float:
    """A phase duration: ``base`` seconds at tempo 1, scaled by 1/tempo, +-spread random."""
    return base / tempo * float(rng.uniform(1.0 - spread, 1.0 + spread))
