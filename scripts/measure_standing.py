"""Measure the AMP humanoid: passive standing on zero targets and random-target PD stability.

For each base gain set (ASE, IsaacGymEnvs) and body (the reference and a stature/mass sweep of
synthetic subjects) it logs: pelvis drop and horizontal drift after ``--seconds`` of all-zero
targets from the standing pose, the final whole-body COM offset behind the ankles, floor force
over weight, the largest kp h^2 / M_ii and the damping-ratio range at the standing pose, and the
max |qvel| of 240 control steps (4 substeps) of random targets per seed ("diverged" if it blows
up). Usage: ``python scripts/measure_standing.py [--seconds 5] [--seeds 3]``.
"""

from __future__ import annotations

import argparse
import logging

import mujoco
import numpy as np

from ergorl.rates import PHYSICS_TIMESTEP_S
from ergorl.sim import humanoid as H
from ergorl.sim import standing as ST
from ergorl.sim import tables as T
from ergorl.sim.gains import GAIN_SETS

log = logging.getLogger("measure_standing")

SWEEP = [(1.55, 50.0, "female"), (1.65, 60.0, "neutral"), (1.75, 75.0, "male"),
         (1.85, 90.0, "male"), (1.95, 100.0, "male")]


def pd_stability_numbers(model: mujoco.MjModel) -> tuple[float, float, float]:
    """Max kp h^2 / M_ii (explicit-stiffness stability) and min/max damping ratio at standing."""
    data = mujoco.MjData(model)
    data.qpos[:] = ST.stand_qpos(model)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    m_ii = np.diag(mass_matrix)[T.HINGE_QVEL]
    kp, kd = model.actuator_gainprm[:, 0], model.dof_damping[T.HINGE_QVEL]
    zeta = kd / (2.0 * np.sqrt(kp * m_ii))
    return float((kp * model.opt.timestep**2 / m_ii).max()), float(zeta.min()), float(zeta.max())


def com_behind_ankles(model: mujoco.MjModel, steps: int) -> float:
    """Whole-body COM x minus mean ankle x after holding zero targets (negative: behind)."""
    data = mujoco.MjData(model)
    data.qpos[:] = ST.stand_qpos(model)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    ankles = np.mean([data.xpos[model.body(b).id, 0] for b in T.FOOT_BODIES])
    return float(data.subtree_com[1, 0] - ankles)


def max_speed_text(model: mujoco.MjModel, seeds: int) -> str:
    speeds = []
    for seed in range(seeds):
        try:
            speeds.append(f"{ST.random_target_rollout(model, 240, seed):.1f}")
        except RuntimeError as error:
            speeds.append(f"diverged ({error})")
    return ", ".join(speeds)


def measure(label: str, model: mujoco.MjModel, steps: int, seeds: int) -> None:
    stand = ST.simulate_standing(model, steps)
    ratio, zeta_min, zeta_max = pd_stability_numbers(model)
    log.info("%-22s mass %6.2f kg  height %.3f m  | drop %6.3f m  drift %6.3f m  COM-ankle x %+.3f m  "
             "GRF/weight %.4f  non-foot contacts %d  final |qdot| %.4f | kp h^2/M %.2f  zeta %.2f-%.2f | "
             "random-target max |qvel|: %s",
             label, model.body_subtreemass[1], ST.standing_height(model), stand.pelvis_drop_m,
             stand.horizontal_drift_m, com_behind_ankles(model, steps), stand.floor_force_n / stand.weight_n,
             stand.non_foot_floor_contacts, stand.max_final_joint_speed, ratio, zeta_min, zeta_max,
             max_speed_text(model, seeds))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="standing time (s)")
    parser.add_argument("--seeds", type=int, default=3, help="random-target rollouts per body")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    steps = round(args.seconds / PHYSICS_TIMESTEP_S)
    for gains in GAIN_SETS:
        log.info("gain set %s", gains)
        measure("reference", H.build_humanoid(None, gains).compile(), steps, args.seeds)
        for stature, mass, gender in SWEEP:
            subject = ST.synthetic_subject(stature, mass, gender)
            measure(f"{mass:.0f} kg {stature} m {gender}", H.build_humanoid(subject, gains).compile(), steps, args.seeds)


if __name__ == "__main__":
    main()
