"""ZMP planning of the walks' COM (issue 24, opt-in ``embedded.walking.PLAN_COM_WITH_ZMP``)."""

from __future__ import annotations

import numpy as np
import pytest

from ergorl.embedded import walking
from ergorl.embedded.subject import BodyMetrics
from ergorl.embedded.zmp import cart_table_zmp, lipm_com
from tests.test_synthetic_motions import HABITS, rest_skeleton

DT = 0.01


def test_lipm_com_tracks_a_step_of_the_zmp_and_rests_at_the_ends():
    t = np.arange(0.0, 6.0, DT)
    reference = np.stack([np.where(t < 3.0, 0.0, 0.1), np.zeros_like(t)], axis=1)
    com = lipm_com(reference, DT, 0.9)
    zmp = cart_table_zmp(com, DT, 0.9)
    assert np.abs(com[[0, -1]] - reference[[0, -1]]).max() < 1e-4
    assert np.median(np.abs(zmp - reference)[:, 0]) < 0.005  # tracks except at the jump
    assert com[:, 0].min() > -0.05 and com[:, 0].max() < 0.15


@pytest.mark.parametrize("turn", [False, True])
def test_planned_walk_keeps_the_zmp_of_its_segments_near_the_support(turn):
    metrics = BodyMetrics.from_rest(rest_skeleton())
    planner = walking.GaitPlanner(walking.WALK, metrics, HABITS, np.random.default_rng(0), 12.0, turn=turn)
    grid = np.arange(-1.0, 13.0, DT)
    before = np.linalg.norm(planner._body_zmp(walking.solve_body_plan(metrics, planner.plan(grid), 0.1), 0.1, DT)
                            - planner.zmp_reference(grid), axis=1)
    com = planner.feasible_com(12.0, 0.1)
    state = walking.solve_body_plan(metrics, planner.plan(grid, com(grid)), 0.1)
    after = np.linalg.norm(planner._body_zmp(state, 0.1, DT) - planner.zmp_reference(grid), axis=1)
    assert np.abs(state.com[:, :2] - com(grid)).max() < 1e-3  # the solver puts the COM where planned
    assert np.median(after) < 0.5 * np.median(before)
    assert np.max(state.leg_residual) < 1e-4  # stance feet stay where planned
