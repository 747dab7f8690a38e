"""The body-plan solver: pelvis height within the legs' reach, analytic leg and arm IK, COM balance.

:func:`solve_body_plan` turns a :class:`~ergorl.embedded.plan.BodyPlan` into local joint
rotations, ``trans`` and world joints (:class:`PoseState`), shifting the pelvis where the plan
asks for balance so that the centre of mass of the body and the load it carries at the hands
(``load_fraction`` = load / body mass, split over both hands as the simulated payload is) lies
over the centre of the support: a worker holding a load counterbalances it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ergorl.embedded import balance
from ergorl.embedded import kinematics as kin
from ergorl.embedded.plan import BodyPlan, FootTracks
from ergorl.embedded.profiles import softmin, softmin_along
from ergorl.embedded.subject import LEFT, RIGHT, BodyMetrics

KNEE_REACH_MIN = np.deg2rad(2.5)  # the pelvis never rises beyond legs this straight
PELVIS_SOFTMIN_TAU = 0.0015  # m: smoothness of the pelvis-height reach limit
SPINE_SPLIT = (0.40, 0.35, 0.25)  # share of trunk rotation taken by spine1, spine2, spine3
NECK_SPLIT = (0.6, 0.4)  # share of neck rotation taken by neck, head
BALANCE_TOLERANCE = 1e-5  # m: COM-over-support convergence
BALANCE_MAX_ITERATIONS = 12
BALANCE_GAIN = 1.25  # pelvis shift per metre of COM error: the COM follows the pelvis with a gain ~0.8


@dataclass(frozen=True)
class PoseState:
    """A solved body plan."""

    local_rotations: np.ndarray  # (N, 24, 3, 3)
    trans: np.ndarray  # (N, 3)
    joints: np.ndarray  # (N, 24, 3)
    com: np.ndarray  # (N, 3) of the body and the carried load
    leg_residual: np.ndarray  # (N, 2)
    arm_residual: np.ndarray  # (N, 2)


def _take(obj: object, index: np.ndarray) -> object:
    """Index every per-frame array of a (nested) plan dataclass."""
    if dataclasses.is_dataclass(obj):
        return dataclasses.replace(obj, **{f.name: _take(getattr(obj, f.name), index)
                                           for f in dataclasses.fields(obj)})
    if isinstance(obj, np.ndarray):
        return obj[index]
    return obj


def pelvis_heights_for_reach(metrics: BodyMetrics, xy: np.ndarray, pelvis_rotation: np.ndarray,
                              ankles: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(N, 2) pelvis heights at which each hip is ``reach`` (N, 2) from its ankle."""
    offsets = metrics.hip_offsets(pelvis_rotation)
    horizontal = xy[:, None, :] + offsets[..., :2] - ankles[..., :2]
    squared = np.sum(horizontal**2, axis=-1)
    vertical = np.sqrt(np.maximum(reach**2 - squared, (0.05 * reach) ** 2))
    return ankles[..., 2] + vertical - offsets[..., 2]


def _leg_reach_limits(metrics: BodyMetrics, xy: np.ndarray, pelvis_rotation: np.ndarray,
                      ankles: np.ndarray) -> np.ndarray:
    """(N, 2) highest pelvis for which each knee stays flexed at least KNEE_REACH_MIN."""
    reach = np.broadcast_to(metrics.leg_reach(KNEE_REACH_MIN), (xy.shape[0], 2))
    return pelvis_heights_for_reach(metrics, xy, pelvis_rotation, ankles, reach)


def reach_limited_height(metrics: BodyMetrics, xy: np.ndarray, pelvis_rotation: np.ndarray,
                          ankles: np.ndarray) -> np.ndarray:
    """(N,) highest pelvis that keeps both knees flexed at least KNEE_REACH_MIN."""
    return np.min(_leg_reach_limits(metrics, xy, pelvis_rotation, ankles), axis=1)


def _pelvis_height(metrics: BodyMetrics, plan: BodyPlan, xy: np.ndarray, pelvis_rotation: np.ndarray,
                   ankles: np.ndarray) -> np.ndarray:
    if plan.pelvis_height is None:  # the straighter leg sets the height, the other bends a little more
        reach = metrics.leg_reach(plan.knee)
        return softmin_along(pelvis_heights_for_reach(metrics, xy, pelvis_rotation, ankles, reach),
                             PELVIS_SOFTMIN_TAU, axis=1)
    limit = reach_limited_height(metrics, xy, pelvis_rotation, ankles)
    return softmin(plan.pelvis_height, limit, PELVIS_SOFTMIN_TAU)


def _set_trunk(local: np.ndarray, plan: BodyPlan) -> None:
    """Spine, neck/head and collar local rotations of the plan."""
    j = kin.JOINT_INDEX
    for name, share in zip(("spine1", "spine2", "spine3"), SPINE_SPLIT):
        flex, twist, side = (share * plan.spine[:, k] for k in range(3))
        local[:, j[name]] = kin.axis_angle_to_matrix(np.stack([flex, twist, side], axis=-1))
    for name, share in zip(("neck", "head"), NECK_SPLIT):
        local[:, j[name]] = kin.rot_x(share * plan.neck)
    local[:, j["left_collar"]] = kin.rot_z(plan.collar[:, LEFT])
    local[:, j["right_collar"]] = kin.rot_z(-plan.collar[:, RIGHT])


def loaded_center_of_mass(joints: np.ndarray, load_fraction: float) -> np.ndarray:
    """(N, 3) centre of mass of the body (joints (N, 24, 3)) and a load of ``load_fraction`` x the
    body mass held half in each hand."""
    hands = joints[:, [kin.JOINT_INDEX["left_hand"], kin.JOINT_INDEX["right_hand"]]].mean(axis=1)
    return (balance.center_of_mass(joints) + load_fraction * hands) / (1.0 + load_fraction)


def _pose_for_pelvis(metrics: BodyMetrics, plan: BodyPlan, xy: np.ndarray, pelvis_rotation: np.ndarray,
                     ankles: np.ndarray, foot_rotations: np.ndarray, load_fraction: float) -> PoseState:
    """Solve legs and arms for a given horizontal pelvis position."""
    skel, j = metrics.skeleton, kin.JOINT_INDEX
    n = plan.n_frames
    pelvis = np.concatenate([xy, _pelvis_height(metrics, plan, xy, pelvis_rotation, ankles)[:, None]], axis=1)
    trans = pelvis - skel.rest[0]
    local = np.broadcast_to(np.eye(3), (n, kin.N_SMPL_JOINTS, 3, 3)).copy()
    local[:, 0] = pelvis_rotation
    _set_trunk(local, plan)
    leg_residual = np.empty((n, 2))
    for s, side in enumerate(kin.SIDES):
        leg = skel.solve_leg(side, pelvis, pelvis_rotation, ankles[:, s], foot_rotations[:, s])
        local[:, j[f"{side}_hip"]] = leg.hip_rotation
        local[:, j[f"{side}_knee"]] = leg.knee_rotation
        local[:, j[f"{side}_ankle"]] = leg.ankle_rotation
        local[:, j[f"{side}_foot"]] = kin.rot_x(-plan.feet.pitch[:, s])  # toes stay flat on the floor
        leg_residual[:, s] = leg.residual
    joints, rotations = skel.forward_kinematics(local, trans)
    shoulders = joints[:, [j["left_shoulder"], j["right_shoulder"]]]
    targets, poles = plan.hands.targets(shoulders, plan.heading, metrics.arm_length)
    arm_residual = np.empty((n, 2))
    for s, side in enumerate(kin.SIDES):
        arm = skel.solve_arm(side, shoulders[:, s], rotations[:, j[f"{side}_collar"]], targets[:, s], poles[:, s])
        local[:, j[f"{side}_shoulder"]] = arm.shoulder_rotation
        local[:, j[f"{side}_elbow"]] = arm.elbow_rotation
        arm_residual[:, s] = arm.residual
    joints, _ = skel.forward_kinematics(local, trans)
    return PoseState(local, trans, joints, loaded_center_of_mass(joints, load_fraction), leg_residual, arm_residual)


def support_centre(metrics: BodyMetrics, feet: FootTracks) -> np.ndarray:
    """(N, 2) centre of the two planned footprints (the balance target)."""
    rotations = feet.rotations()
    ankles = feet.ankles(metrics.skeleton)
    centres = [balance.foot_corners(ankles[:, s], feet.pivot[:, s], rotations[:, s], metrics.footprint).mean(axis=1)
               for s in (LEFT, RIGHT)]
    return (centres[0] + centres[1]) / 2.0


def solve_body_plan(metrics: BodyMetrics, plan: BodyPlan, load_fraction: float = 0.0) -> PoseState:
    """IK for every frame; where ``balance`` > 0 the pelvis shifts to bring the COM of body and
    load (``load_fraction`` of the body mass at the hands; 0: no load) over the feet (over the
    plan's ``com_target`` where it has one: a dynamically planned COM, e.g. of a walk).

    The shift that balances fully is found by fixed-point iteration (the COM follows the pelvis
    with a gain just below one), then applied in proportion to ``balance``.
    """
    pelvis_rotation = kin.world_orientation(plan.heading, plan.pelvis_pitch)
    foot_rotations = plan.feet.rotations()
    ankles = plan.feet.ankles(metrics.skeleton)
    offset = np.zeros_like(plan.pelvis_xy)
    active = np.flatnonzero(plan.balance > 0.0)
    if active.size:
        sub = _take(plan, active)
        target = support_centre(metrics, sub.feet) if plan.com_target is None else sub.com_target
        shift = np.zeros((active.size, 2))
        for _ in range(BALANCE_MAX_ITERATIONS):
            state = _pose_for_pelvis(metrics, sub, sub.pelvis_xy + shift, pelvis_rotation[active],
                                     ankles[active], foot_rotations[active], load_fraction)
            error = target - state.com[:, :2]
            if np.max(np.abs(error)) < BALANCE_TOLERANCE:
                break
            shift += BALANCE_GAIN * error
        offset[active] = shift
    xy = plan.pelvis_xy + plan.balance[:, None] * offset
    return _pose_for_pelvis(metrics, plan, xy, pelvis_rotation, ankles, foot_rotations, load_fraction)
