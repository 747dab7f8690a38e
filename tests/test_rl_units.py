"""RL stage units without workflow results: state encodings, curriculum, reward shaping, settings, encoder."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ergorl.errors import ConfigError
from ergorl.rl.curriculum import check_terminal_penalty, curriculum_at, max_step_cost
from ergorl.rl.policy import HistoryEncoder
from ergorl.rl.reward import shaped
from ergorl.rl.settings import JOINT_GROUPS, Curriculum, EnvSettings, Method, methods_from_config
from ergorl.rl.state import (
    COMPACT_FRAME_SIZE, FULL_FRAME_SIZE, JOINT_CHAINS, axis_rotation, compact_frame, full_frame, joint_rotations_6d,
    quat_to_matrix, six_d,
)
from ergorl.sim import humanoid as H
from ergorl.sim import standing as ST
from ergorl.sim.tables import JOINT_NAMES

BOUNDS = {g: 0.1 for g in JOINT_GROUPS}


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> mujoco.MjModel:
    xml = H.write_humanoid_xml(ST.synthetic_subject(1.7, 68.0, "neutral"), tmp_path_factory.mktemp("rl") / "s.xml")
    return mujoco.MjModel.from_xml_path(str(xml))


def test_joint_rotations_are_mujocos_body_rotations(model):
    """6D of each joint = 6D of parent^T child from MuJoCo's forward kinematics (hinges composed in chain order)."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    data.qpos[7:] = rng.uniform(-0.9, 0.9, 28)
    data.qpos[3:7] = Rotation.random(random_state=1).as_quat(scalar_first=True)
    mujoco.mj_kinematics(model, data)
    encoded = joint_rotations_6d(data.qpos[7:]).reshape(len(JOINT_CHAINS), 6)
    assert len(JOINT_CHAINS) == 12 and sum(len(c.hinges) for c in JOINT_CHAINS) == 28
    for i, chain in enumerate(JOINT_CHAINS):
        body = model.jnt_bodyid[model.joint(JOINT_NAMES[chain.hinges[0]]).id]
        parent = model.body_parentid[body]
        relative = data.xmat[parent].reshape(3, 3).T @ data.xmat[body].reshape(3, 3)
        np.testing.assert_allclose(encoded[i], six_d(relative), atol=1e-12, err_msg=chain.name)
    np.testing.assert_allclose(quat_to_matrix(data.qpos[3:7]), data.xmat[model.body("pelvis").id].reshape(3, 3), atol=1e-12)


@given(st.floats(-np.pi, np.pi), st.sampled_from([0, 1, 2]))
def test_axis_rotations_match_scipy(angle, axis):
    np.testing.assert_allclose(axis_rotation(np.array([angle]), axis)[0],
                               Rotation.from_euler("xyz"[axis], angle).as_matrix(), atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-5, 5), st.floats(-5, 5), st.integers(0, 2**16))
def test_states_are_encoded_in_the_heading_frame(yaw, dx, dy, seed):
    """Turning and shifting the whole state about the vertical leaves its encodings unchanged."""
    rng = np.random.default_rng(seed)
    qpos = np.concatenate([[0.3, -0.2, 0.9], Rotation.from_euler("xyz", rng.uniform(-0.5, 0.5, 3)).as_quat(scalar_first=True),
                           rng.uniform(-1, 1, 28)])
    qvel = rng.normal(size=34)
    turn = Rotation.from_euler("z", yaw)
    moved = qpos.copy()
    moved[:3] = turn.apply(qpos[:3]) + [dx, dy, 0.0]
    moved[3:7] = (turn * Rotation.from_quat(qpos[3:7], scalar_first=True)).as_quat(scalar_first=True)
    moved_vel = qvel.copy()
    moved_vel[:3] = turn.apply(qvel[:3])  # world-frame linear velocity turns; the local angular one does not
    for encode, size in ((compact_frame, COMPACT_FRAME_SIZE), (full_frame, FULL_FRAME_SIZE)):
        a, b = encode(qpos, qvel, 1 / 30), encode(moved, moved_vel, 1 / 30)
        assert a.shape == (size,)
        np.testing.assert_allclose(a, b, atol=1e-9)


@given(st.floats(0, 1e3, allow_nan=False), st.floats(1e-3, 10))
def test_shaped_terms_lie_in_minus_one_to_zero(error, scale):
    value = float(shaped(error, scale))
    assert -1.0 <= value <= 0.0
    assert value == 0.0 if error == 0 else True
    assert float(shaped(error + 1.0, scale)) <= value


def _curriculum() -> Curriculum:
    return Curriculum.from_config([
        {"step": 0, "task": 0.6, "smooth": 0.2, "energy": 0.1, "physics": 0.1, "risk": 0.0, "payload_scale": 0.5},
        {"step": 100, "task": 0.4, "smooth": 0.1, "energy": 0.05, "physics": 0.05, "risk": 0.2},
    ])


def test_the_curriculum_is_a_pure_piecewise_linear_function_of_the_timestep():
    c = _curriculum()
    assert curriculum_at(c, -5).weights == curriculum_at(c, 0).weights
    assert curriculum_at(c, 0).weights["risk"] == 0.0 and curriculum_at(c, 0).payload_scale == 0.5
    middle = curriculum_at(c, 50)
    assert middle.weights["risk"] == pytest.approx(0.1) and middle.weights["task"] == pytest.approx(0.5)
    assert middle.payload_scale == pytest.approx(0.75)
    assert curriculum_at(c, 10**9).weights == curriculum_at(c, 100).weights
    assert curriculum_at(c, 37) == curriculum_at(c, 37)
    risk = [curriculum_at(c, t).weights["risk"] for t in range(0, 120, 5)]
    assert risk == sorted(risk)


def test_a_curriculum_where_dying_pays_is_refused():
    c = _curriculum()
    assert max_step_cost(c.points[-1].weights, alpha_tail=1.0) == pytest.approx(1.0)
    check_terminal_penalty(c, terminal_penalty=100.0, alpha_tail=1.0)
    with pytest.raises(ConfigError, match="end episodes early"):
        check_terminal_penalty(c, terminal_penalty=50.0, alpha_tail=1.0)
    with pytest.raises(ConfigError, match="steps must increase"):
        Curriculum.from_config([{"step": 10}, {"step": 10}])
    with pytest.raises(ConfigError, match="unknown keys"):
        Curriculum.from_config([{"step": 0, "tsk": 1.0}])


def test_env_settings_name_the_bad_key():
    settings = EnvSettings(BOUNDS)
    assert settings.bounds().shape == (28,) and (settings.bounds() == 0.1).all()
    with pytest.raises(ConfigError, match="missing .'knee'"):
        EnvSettings({g: 0.1 for g in JOINT_GROUPS if g != "knee"})
    with pytest.raises(ConfigError, match="residual_filter"):
        EnvSettings(BOUNDS, residual_filter=1.0)
    with pytest.raises(ConfigError, match="rl.methods is empty"):
        methods_from_config({})
    assert methods_from_config({"a": {"subject": False}})["a"] == Method("a", risk=True, alpha_tail=1.0, subject=False)
    with pytest.raises(ConfigError, match="alpha_tail"):
        Method.from_config("b", {"alpha_tail": -1})


def test_the_history_encoder_shares_one_frame_layer():
    import gymnasium as gym

    space = gym.spaces.Box(-10, 10, shape=(4 * 41 + 7,), dtype=np.float32)
    encoder = HistoryEncoder(space, history_frames=4, frame_features=3)
    assert encoder.features_dim == 4 * 3 + 7
    x = torch.randn(5, 4 * 41 + 7)
    out = encoder(x)
    assert out.shape == (5, 19)
    torch.testing.assert_close(out[:, 3:6], encoder.frame(x[:, 41:82]))  # frame 2 through the same layer
    torch.testing.assert_close(out[:, 12:], x[:, 164:])
    with pytest.raises(ValueError, match="fewer than the history"):
        HistoryEncoder(gym.spaces.Box(-1, 1, shape=(10,)), history_frames=4)


def test_initial_residual_from_anatomical_motions_sets_the_policy_mean():
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from ergorl.errors import ConfigError
    from ergorl.rl.policy import anatomical_residual, set_initial_residual
    from ergorl.sim.tables import JOINT_NAMES

    residual = anatomical_residual({"elbow_flexion": 0.2, "shoulder_flexion": -0.1})
    assert residual[JOINT_NAMES.index("right_elbow")] == residual[JOINT_NAMES.index("left_elbow")] == -0.2
    assert residual[JOINT_NAMES.index("right_shoulder_y")] == 0.1  # shoulder flexion is -y: less flexion, +y
    assert np.count_nonzero(residual) == 4
    with pytest.raises(ConfigError, match="elbow_twist"):
        anatomical_residual({"elbow_twist": 0.1})
    space = gym.spaces.Box(-3.0, 3.0, (28,), np.float32)
    env = gym.make("Pendulum-v1")
    env.action_space = space
    model = PPO("MlpPolicy", env, device="cpu", seed=0, policy_kwargs={"log_std_init": -3.0})
    with torch.no_grad():
        model.policy.action_net.weight.mul_(0.0)
    bounds = np.full(28, 0.25)
    set_initial_residual(model.policy, residual, bounds)
    u, _ = model.predict(np.zeros(3, np.float32), deterministic=True)
    np.testing.assert_allclose(bounds * np.tanh(u), residual, atol=1e-6)


class _StreamBatch:
    """A stand-in for CorrectionBatch that records the first draws of each slot's episode stream."""

    render_mode = None

    def __init__(self, n: int) -> None:
        from types import SimpleNamespace

        self.n = n
        self.settings = SimpleNamespace(action_clip=3.0, obs_clip=10.0)
        self.stats = SimpleNamespace(mean=np.zeros(5))
        self.draws: dict[int, tuple[int, ...]] = {}

    def reset_slot(self, i, rng, options=None):
        self.draws[i] = tuple(int(x) for x in rng.integers(0, 2 ** 62, size=4))
        return {}

    def observe(self):
        return np.zeros((self.n, 5), dtype=np.float32)


def _env_draws(seed, n: int = 16) -> list[tuple[int, ...]]:
    from ergorl.rl.vec_env import CorrectionVecEnv

    batch = _StreamBatch(n)
    venv = CorrectionVecEnv(batch)  # type: ignore[arg-type]
    venv.seed(seed)
    venv.reset()
    return [batch.draws[i] for i in range(n)]


def test_env_streams_are_spawned_so_neighbouring_seeds_share_none():
    """Seeds k and k + 1 share no env stream (with SB3's seed + i they would share 15 of 16)."""
    from gymnasium.utils import seeding

    from ergorl.rl.vec_env import env_streams, stream

    for k in (0, 1, 7):
        a, b = _env_draws(k), _env_draws(k + 1)
        assert len(set(a)) == 16 and not set(a) & set(b)
        assert a == _env_draws(k)  # reproducible
        assert a == [tuple(int(x) for x in stream(s).integers(0, 2 ** 62, size=4)) for s in env_streams(k, 16)]
    shifted = [[tuple(int(x) for x in seeding.np_random(k + i)[0].integers(0, 2 ** 62, size=4)) for i in range(16)]
               for k in (0, 1)]
    assert len(set(shifted[0]) & set(shifted[1])) == 15  # what seed + i did: the failure this test guards
    assert not set(_env_draws((3, 512))) & set(_env_draws(3))  # a resumed segment's (seed, timestep) streams


def test_training_logs_name_survival_apart_from_success():
    """EpisodeStatsCallback logs rollout/survived_rate from the summaries' ``survived`` (a clip end
    counts as survived); nothing is logged as success (the objective is not evaluated in training)."""
    from types import SimpleNamespace

    from ergorl.rl.callbacks import EpisodeStatsCallback

    logged: dict[str, float] = {}
    callback = EpisodeStatsCallback(window=3)
    callback.model = SimpleNamespace(logger=SimpleNamespace(record=lambda key, value: logged.__setitem__(key, value)))
    callback._on_rollout_start()
    for survived in (True, False, True, True):
        callback.locals = {"infos": [{"mu_hat": 0.2, "rho_hat": 0.1,
                                      "episode_summary": {"survived": survived, "steps": 5, "termination": None}}]}
        callback._on_step()
    callback._on_rollout_end()
    assert logged["rollout/survived_rate"] == pytest.approx(2 / 3)  # the last 3 episodes
    assert not any("success" in key for key in logged)
    assert logged["rollout/mu_hat_mean"] == pytest.approx(0.2)


@settings(max_examples=60, deadline=None)
@given(st.floats(0, 1), st.floats(0, 1), st.sampled_from([0.0, 1.0]), st.floats(0.2, 0.8), st.floats(0.05, 1.0))
def test_the_scaled_risk_term_is_the_papers_at_unit_scale_and_stays_within_its_bound(mu, rho, alpha, centre, scale):
    from ergorl.rl.risk_shaping import risk_term

    m, r = np.array([mu]), np.array([rho])
    assert risk_term(m, r, alpha)[0] == pytest.approx(-(mu + alpha * rho))  # c = 0, s = 1: unchanged
    value = risk_term(m, r, alpha, centre, scale)[0]
    assert -(1 + alpha) <= value <= 1 + alpha  # the terminal-penalty bound still holds
    lower = risk_term(m - 0.01, r, alpha, centre, scale)[0]
    assert lower >= value  # less risk never earns less
    raw = (centre - (mu + alpha * rho)) / scale
    if -(1 + alpha) < raw and raw + 0.01 / scale < 1 + alpha:  # inside the resolved band: slope 1 / s
        assert lower - value == pytest.approx(0.01 / scale, rel=1e-6, abs=1e-9)
    assert risk_term(np.array([np.nan]), r, alpha, centre, scale)[0] == -(1 + alpha)
