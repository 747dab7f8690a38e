"""Static risk of postures and the kinematic headroom of bounded joint corrections.

How much lower could the fused risk of a frame be if the body held another posture within the
residual bounds? :class:`StaticRisk` scores static postures (zero velocity and acceleration) of
one humanoid with one payload and one worker's descriptors by the rule risk of
:mod:`ergorl.risk.features`, and :func:`search_headroom` looks for the lowest-risk joint offsets
inside a box, under three constraint sets:

``free``       any offsets in the box;
``hands``      both hands within ``hand_tolerance_m`` (5 cm) of the reference posture's (the arms
               re-solved by damped least squares to hold the load while the rest moves);
``balanced``   ``hands``, and the centre of gravity (body + payload) over the feet's support.

The static model (documented choices):

* **Feet planted.** The offsets move the hinges; the root is translated so that the mean position
  of the two soles stays where the reference has it (its orientation is kept), and both feet
  count as on the floor (REBA legs bilateral).
* **Posture score**: the graded REBA of the posture cues (:func:`~ergorl.risk.features.frame_terms`),
  no activity point (a static posture).
* **Lumbar**: the L5/S1 wrench of the upper body (top-down, :mod:`ergorl.sim.lumbar`) with the
  payload at the hands: exact for a static posture.
* **Joint moments**: shoulders and elbows top-down from MuJoCo's ``cfrc_int`` (exact statically,
  :mod:`ergorl.sim.joint_loads`); knees and hips bottom-up from a static ground reaction: the
  weight of body and payload split between the feet by where the centre of gravity lies between
  the sole centres (lever rule), each foot's share acting vertically at its sole centre, its
  moment about the knee (hinge axis) and the hip (whole vector). The legs' own weights below the
  joint are left out (a few N m).

The search is a seeded random search with local refinement: ``samples`` uniform draws in the box
(and zero, the reference itself), then ``refine_rounds`` rounds of ``refine_samples`` Gaussian
steps around each constraint set's best, with shrinking spread, clipped to the box, then up to
``descent_steps`` greedy steps (every hinge set to each of -1, -1/2, 0, 1/2, 1 times its bound,
the best single move kept, until none improves). What it finds
is an upper bound on the lowest risk (a lower bound on the headroom).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ergorl.risk.features import (
    FeatureSpec, capability_ratios, frame_terms, lumbar_points, lumbar_term, strength_term, worker_lumbar_limit_n,
    worker_strength_nm,
)
from ergorl.risk.posture import BODIES, FRAMES
from ergorl.sim.contacts import SoleFootprints
from ergorl.sim.joint_loads import GROUP_NAMES, JOINT_GROUPS, JointMoments
from ergorl.sim.lumbar import LumbarWrench
from ergorl.sim.safety import centre_of_gravity, downward_loads
from ergorl.sim.support import support_polygon
from ergorl.sim.tables import FREE_JOINT_NV, HAND_BODIES, HINGE_QPOS, JOINT_NAMES, ROOT_BODY, ROOT_POS, SOLE_GEOMS

CONSTRAINTS: tuple[str, ...] = ("free", "hands", "balanced")
HAND_TOLERANCE_M = 0.05


@dataclass(frozen=True)
class StaticScores:
    """Rule risks and their parts for ``n`` static postures."""

    fused: np.ndarray  # (n,) the fused rule risk, 1..15
    reba_steps: np.ndarray  # (n,) the previous rule (smooth REBA + NIOSH lumbar points)
    graded: np.ndarray  # (n,) graded REBA
    lumbar: np.ndarray  # (n,) lumbar term
    strength: np.ndarray  # (n,) strength term
    hand_error_m: np.ndarray  # (n,) the larger hand's distance from the reference posture's
    balance_margin_m: np.ndarray  # (n,) centre of gravity inside the support (+) or outside (-)


class StaticRisk:
    """Scores static postures of one humanoid, payload and worker (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, subject: np.ndarray, payload_kg: float, spec: FeatureSpec,
                 support_buffer_m: float = 0.01) -> None:
        self.model, self.spec, self.payload_kg = model, spec, float(payload_kg)
        self.data = mujoco.MjData(model)
        self.subject = np.asarray(subject, dtype=float)
        self.limit_n = float(worker_lumbar_limit_n(self.subject)[0])
        self.strength_nm = worker_strength_nm(self.subject)[0]
        self.support_buffer_m = support_buffer_m
        self._lumbar = LumbarWrench(model)
        self._moments = JointMoments(model)
        self._footprints = SoleFootprints(model)
        self._bodies = np.array([model.body(b).id for b in BODIES])
        self._frames = np.array([model.body(b).id for b in FRAMES])
        self._hands = np.array([model.body(b).id for b in HAND_BODIES])
        self._soles = np.array([model.geom(g).id for g in SOLE_GEOMS])
        self._root = model.body(ROOT_BODY).id
        self._weight_n = float(model.body_subtreemass[self._root] * -model.opt.gravity[2])
        legs = {g: JOINT_GROUPS[g][0] for g in ("knee", "hip")}
        self._leg_joints = {g: [int(model.body_jntadr[model.body(b).id]) for b in sides] for g, sides in legs.items()}
        self.data.xfrc_applied[self._hands, 2] = -self.payload_kg * -model.opt.gravity[2] / len(self._hands)
        self._arm_sides = [np.array([j for j, name in enumerate(JOINT_NAMES) if name.startswith(side)
                                     and ("shoulder" in name or "elbow" in name)]) for side in ("right", "left")]
        self.arm_hinges = np.concatenate(self._arm_sides)
        ranges = model.jnt_range[[model.joint(name).id for name in JOINT_NAMES]]
        self._hinge_low, self._hinge_high = ranges[:, 0], ranges[:, 1]

    def offset_box(self, reference_qpos: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) hinge offsets (n_hinges,) that stay within ``bounds`` and keep the reference
        posture plus the offset inside the joint ranges."""
        ref = np.asarray(reference_qpos, dtype=float)[HINGE_QPOS]
        low = np.minimum(np.maximum(-bounds, self._hinge_low - ref), 0.0)
        high = np.maximum(np.minimum(bounds, self._hinge_high - ref), 0.0)
        return low, high

    def hand_positions(self, qpos: np.ndarray) -> np.ndarray:
        """(2, 3) positions (body COMs) of the hands at ``qpos``."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xipos[self._hands].copy()

    def hold_hands(self, qpos: np.ndarray, reference_qpos: np.ndarray, hands: np.ndarray, bounds: np.ndarray,
                   iterations: int = 8, damping: float = 0.05) -> np.ndarray:
        """``qpos`` (n, nq) with each arm's hinges (shoulder, elbow) re-solved by damped least
        squares to put its hand at ``hands`` (2, 3), within ``bounds`` (n_hinges,) of the reference's
        hinges and the joint ranges: the arms holding the load while the rest of the body moves."""
        m, d = self.model, self.data
        out = np.array(qpos, dtype=float)
        ref = np.asarray(reference_qpos, dtype=float)[HINGE_QPOS]
        low = np.maximum(ref - bounds, self._hinge_low)
        high = np.minimum(ref + bounds, self._hinge_high)
        jac = np.zeros((3, m.nv))
        for k in range(len(out)):
            d.qpos[:] = out[k]
            for _ in range(iterations):
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                for side, (body, hinges) in enumerate(zip(self._hands, self._arm_sides)):
                    error = hands[side] - d.xipos[body]
                    mujoco.mj_jacBodyCom(m, d, jac, None, body)
                    j = jac[:, hinges + FREE_JOINT_NV]
                    step = j.T @ np.linalg.solve(j @ j.T + damping**2 * np.eye(3), error)
                    q = d.qpos[HINGE_QPOS]
                    q[hinges] = np.clip(q[hinges] + step, low[hinges], high[hinges])
                    d.qpos[HINGE_QPOS] = q
            out[k] = d.qpos
        return out

    def planted(self, reference_qpos: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """qpos of ``offsets`` (n, n_hinges) on the reference posture, the root translated so the
        soles' mean position stays the reference's (n, nq)."""
        m, d = self.model, self.data
        d.qpos[:] = reference_qpos
        mujoco.mj_kinematics(m, d)
        anchor = d.geom_xpos[self._soles].mean(axis=0).copy()
        out = np.tile(np.asarray(reference_qpos, dtype=float), (len(offsets), 1))
        out[:, HINGE_QPOS] += offsets
        for k in range(len(out)):
            d.qpos[:] = out[k]
            mujoco.mj_kinematics(m, d)
            out[k, ROOT_POS] += anchor - d.geom_xpos[self._soles].mean(axis=0)
        return out

    def score(self, qpos: np.ndarray, reference_hands: np.ndarray) -> StaticScores:
        """The scores of postures ``qpos`` (n, nq), hands compared with ``reference_hands`` (2, 3)."""
        m, d = self.model, self.data
        n = len(qpos)
        xpos = np.empty((n, len(BODIES), 3))
        xmat = np.empty((n, len(FRAMES), 3, 3))
        compression, flexion = np.empty(n), np.empty(n)
        moments = np.empty((n, len(GROUP_NAMES)))
        hand_error, margin = np.empty(n), np.empty(n)
        loads = downward_loads(d)
        for k in range(n):
            d.qpos[:] = qpos[k]
            d.qvel[:] = 0.0
            d.qacc[:] = 0.0
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            lumbar = self._lumbar(d)
            compression[k], flexion[k] = lumbar.compression_n, lumbar.flexion_moment_nm
            moments[k] = self._moments(d)
            xpos[k], xmat[k] = d.xpos[self._bodies], d.xmat[self._frames].reshape(-1, 3, 3)
            hand_error[k] = np.linalg.norm(d.xipos[self._hands] - reference_hands, axis=1).max()
            com = tuple(d.subtree_com[self._root].tolist())
            cog = centre_of_gravity(com, self._weight_n, loads) if loads else com
            moments[k, :2] = self._static_leg_moments(cog)
            self._footprints.clear()
            polygon = support_polygon(self._footprints.points(d, (True, True)), self.support_buffer_m)
            margin[k] = -math.inf if polygon is None else polygon.margin(cog[0], cog[1])
        feet = np.ones((n, 2), dtype=bool)
        cues, smooth, graded = frame_terms(xpos, xmat, feet, self.payload_kg, self.spec.coupling)
        graded, smooth = graded[:, 0], smooth[:, 0]
        lumbar_part = lumbar_term(compression / self.limit_n, self.spec)
        strength_part = strength_term(capability_ratios(moments, flexion, self.strength_nm), self.spec)
        fused = np.clip(graded + lumbar_part + strength_part, 1.0, 15.0)
        steps = np.clip(smooth + lumbar_points(compression, self.spec), 1.0, 15.0)
        return StaticScores(fused, steps, graded, lumbar_part, strength_part, hand_error, margin)

    def _static_leg_moments(self, cog: tuple[float, float, float]) -> np.ndarray:
        """(knee, hip) moments of the static ground reaction (module docstring), larger side."""
        d = self.data
        soles = d.geom_xpos[self._soles]  # right, left sole centres
        axis = soles[1, :2] - soles[0, :2]
        share_left = float(np.clip(np.dot(np.asarray(cog[:2]) - soles[0, :2], axis) / max(np.dot(axis, axis), 1e-9), 0, 1))
        total = self._weight_n + self.payload_kg * -self.model.opt.gravity[2]
        forces = np.array([[0.0, 0.0, (1.0 - share_left) * total], [0.0, 0.0, share_left * total]])
        out = []
        for group, hinge in (("knee", True), ("hip", False)):
            joints = self._leg_joints[group]
            moment = np.cross(soles - d.xanchor[joints], forces)
            size = np.abs(np.einsum("ij,ij->i", moment, d.xaxis[joints])) if hinge else np.linalg.norm(moment, axis=1)
            out.append(size.max())
        return np.array(out)


@dataclass(frozen=True)
class HeadroomResult:
    """The reference's risk and the best posture found per constraint set."""

    reference: StaticScores  # n = 1
    best_risk: dict[str, float]  # constraint -> lowest fused risk found
    best_offsets: dict[str, np.ndarray] = field(repr=False)  # constraint -> (n_hinges,) offsets
    best_scores: dict[str, StaticScores] = field(repr=False)  # constraint -> its scores (n = 1)


def feasible(scores: StaticScores, constraint: str, hand_tolerance_m: float = HAND_TOLERANCE_M) -> np.ndarray:
    """Which postures satisfy ``constraint`` (:data:`CONSTRAINTS`)."""
    if constraint == "free":
        return np.ones(len(scores.fused), dtype=bool)
    hands = scores.hand_error_m <= hand_tolerance_m
    return hands if constraint == "hands" else hands & (scores.balance_margin_m >= 0.0)


def _take(scores: StaticScores, k: int) -> StaticScores:
    return StaticScores(**{name: np.asarray(getattr(scores, name))[k:k + 1] for name in StaticScores.__dataclass_fields__})


def search_headroom(static: StaticRisk, reference_qpos: np.ndarray, bounds: np.ndarray, rng: np.random.Generator,
                    samples: int = 160, refine_rounds: int = 3, refine_samples: int = 40, descent_steps: int = 6,
                    hand_tolerance_m: float = HAND_TOLERANCE_M) -> HeadroomResult:
    """The lowest fused risk found within ``|offset_j| <= bounds[j]`` under each constraint set
    (module docstring). Candidates for ``hands`` and ``balanced`` have their arms re-solved to
    hold the load (:meth:`StaticRisk.hold_hands`); every candidate counts for every constraint it
    satisfies, so the bests are ordered (free <= hands <= balanced), and the reference posture
    (zero offsets) is always a candidate."""
    bounds = np.asarray(bounds, dtype=float)
    n_hinges = len(bounds)
    zero = np.zeros((1, n_hinges))
    hands = static.hand_positions(static.planted(reference_qpos, zero)[0])
    reference = static.score(static.planted(reference_qpos, zero), hands)
    best: dict[str, tuple[float, np.ndarray, StaticScores]] = {}

    def evaluate(offsets: np.ndarray, hold: bool) -> None:
        qpos = static.planted(reference_qpos, offsets)
        if hold:
            qpos = static.hold_hands(qpos, reference_qpos, hands, bounds)
        scores = static.score(qpos, hands)
        realised = qpos[:, HINGE_QPOS] - np.asarray(reference_qpos)[HINGE_QPOS]
        for constraint in CONSTRAINTS:
            ok = feasible(scores, constraint, hand_tolerance_m)
            if not ok.any():
                continue
            k = int(np.argmin(np.where(ok, scores.fused, np.inf)))
            if constraint not in best or scores.fused[k] < best[constraint][0]:
                best[constraint] = (float(scores.fused[k]), realised[k].copy(), _take(scores, k))

    evaluate(np.concatenate([zero, rng.uniform(-1.0, 1.0, (samples, n_hinges)) * bounds]), hold=False)
    body = rng.uniform(-1.0, 1.0, (samples, n_hinges)) * bounds
    body[:, static.arm_hinges] = 0.0
    evaluate(np.concatenate([zero, body]), hold=True)
    levels = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    for constraint in CONSTRAINTS:
        spread = 0.3
        for _ in range(refine_rounds):
            if constraint not in best:
                break
            steps = best[constraint][1] + rng.normal(0.0, spread, (refine_samples, n_hinges)) * bounds
            evaluate(np.clip(steps, -bounds, bounds), hold=constraint != "free")
            spread *= 0.5
        for _ in range(descent_steps):  # greedy: every hinge set to every level, the best move kept
            if constraint not in best:
                break
            before = best[constraint][0]
            moves = np.repeat(best[constraint][1][None], n_hinges * len(levels), axis=0)
            moves[np.arange(len(moves)), np.repeat(np.arange(n_hinges), len(levels))] = np.tile(levels, n_hinges) * np.repeat(bounds, len(levels))
            evaluate(moves, hold=constraint != "free")
            if best[constraint][0] >= before - 1e-6:
                break
    return HeadroomResult(reference, {c: v[0] for c, v in best.items()}, {c: v[1] for c, v in best.items()},
                          {c: v[2] for c, v in best.items()})


def hinge_groups(group_names: tuple[str, ...] | list[str], joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """The residual-bound group of every hinge (``rl.env.residual_bound_rad`` keys: a hinge belongs
    to the group its name starts with or contains as ``_<group>``)."""
    out = []
    for name in joint_names:
        group = next((g for g in group_names if name.startswith(g) or f"_{g}" in name), None)
        if group is None:
            raise KeyError(f"hinge {name!r} belongs to none of the residual-bound groups {sorted(group_names)}")
        out.append(group)
    return tuple(out)


def joint_group_bounds(groups: Mapping[str, float], joint_names: tuple[str, ...], scale: float = 1.0) -> np.ndarray:
    """Per-hinge bounds (n_hinges,) from per-group bounds, times ``scale``."""
    return np.array([scale * float(groups[g]) for g in hinge_groups(list(groups), joint_names)])


def gradedness(static: StaticRisk, reference_qpos: np.ndarray, groups: Mapping[str, float],
               joint_names: tuple[str, ...], step_rad: float = 0.05) -> dict[str, dict[str, float]]:
    """Mean |change| of the fused and of the previous rule risk when each hinge of a joint group
    moves by +-``step_rad`` alone (feet planted): rule -> group -> mean |delta|."""
    names = list(groups)
    group_of = np.array([names.index(g) for g in hinge_groups(names, joint_names)])
    offsets = []
    for j in range(len(joint_names)):
        for sign in (1.0, -1.0):
            o = np.zeros(len(joint_names))
            o[j] = sign * step_rad
            offsets.append(o)
    offsets = np.array(offsets)
    planted = static.planted(reference_qpos, np.concatenate([np.zeros((1, len(joint_names))), offsets]))
    scores = static.score(planted, static.hand_positions(planted[0]))
    out: dict[str, dict[str, float]] = {"fused": {}, "reba_steps": {}}
    hinge_of_row = np.repeat(np.arange(len(joint_names)), 2)
    for rule in out:
        values = getattr(scores, rule)
        delta = np.abs(values[1:] - values[0])
        for g, name in enumerate(names):
            rows = group_of[hinge_of_row] == g
            out[rule][name] = float(delta[rows].mean()) if rows.any() else math.nan
    return out
