"""The correction environment on the smoke workflow's results: contracts, RTO equality, reward."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ergorl.configfile import load_config
from ergorl.errors import ConfigError
from ergorl.risk.features import SUBJECT_FIELDS
from ergorl.rl.build import env_config, make_batch, make_env, make_vec_env
from ergorl.rl.observation import ObservationLayoutMismatch, ObservationStats, layout_slices, observation_layout
from ergorl.rl.rollout import run_episodes, zero_policy
from ergorl.rl.settings import EnvArtifacts, make_library
from ergorl.rl.vec_env import CorrectionVecEnv, env_streams, stream

pytestmark = pytest.mark.slow  # needs the smoke workflow's results


@pytest.fixture(scope="module")
def smoke(smoke_workdir):
    config = load_config(smoke_workdir / "config" / "smoke.yaml")
    artifacts = EnvArtifacts.under(smoke_workdir)
    return config, artifacts


@pytest.fixture(scope="module")
def library(smoke):
    config, artifacts = smoke
    return make_library(env_config(config), artifacts)


def test_gymnasium_and_sb3_env_checkers_pass(smoke, library):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    config, artifacts = smoke
    env = make_env("proposed", config, artifacts, library=library)
    check_env(env, skip_render_check=True)
    sb3_check_env(make_env("proposed", config, artifacts, library=library), warn=True)
    assert env.action_space.shape == (28,) and env.action_space.high[0] == 3.0
    assert env.observation_space.shape == (1661,)


def test_registered_with_gymnasium(smoke_workdir, monkeypatch):
    import gymnasium as gym

    import ergorl.rl  # noqa: F401  (registers the id)

    monkeypatch.chdir(smoke_workdir)
    env = gym.make("ergorl/Correction-v0", method="no_subject", config="config/smoke.yaml")
    obs, info = env.reset(seed=3)
    assert obs.shape == (1652,) and info["clip_id"]


def test_zero_action_reproduces_the_rto_episodes(smoke, library):
    """u = 0: the same steps, termination reason and L5/S1 peak as reference_rollouts' episodes."""
    config, artifacts = smoke
    rto = pd.read_parquet(artifacts.root / "results/rto/rollouts.parquet")
    rto = rto[rto.clip_id.isin(library.clip_ids)]
    episodes = [{"clip_id": r.clip_id, "scene_index": int(r.scene_index), "start_frame": 0} for r in rto.itertuples()]
    table = run_episodes(make_batch("proposed", 6, config, artifacts, library=library), zero_policy, episodes)
    merged = table.merge(rto, on=["clip_id", "scene_index"], suffixes=("", "_rto"))
    assert len(merged) == len(rto) > 10
    assert (merged.steps == merged.steps_rto).all()
    assert (merged.termination == merged.termination_reason).all()
    assert (merged.survived == merged.success).all()  # the RTO rollouts' "success" is no termination
    np.testing.assert_allclose(merged.peak_l5s1_n, merged.peak_l5s1_n_rto, rtol=0, atol=1e-6)
    np.testing.assert_allclose(merged.payload_kg, merged.payload_kg_rto, rtol=0, atol=1e-9)
    assert (merged.residual == 0).all()


def test_run_episodes_with_more_slots_than_episodes(smoke, library):
    config, artifacts = smoke
    episodes = [{"clip_id": library.clip_ids[1], "scene_index": 1, "start_frame": 200},
                {"clip_id": library.clip_ids[0], "scene_index": 0, "start_frame": 220}]
    table = run_episodes(make_batch("spo", 4, config, artifacts, library=library, risk=False), zero_policy, episodes)
    assert list(table.episode) == [0, 1] and list(table.clip_id) == [e["clip_id"] for e in episodes]
    assert table.steps.max() <= 40 and table.mu_hat.isna().all()


def test_the_single_env_and_the_vector_env_are_the_same_code(smoke, library):
    config, artifacts = smoke
    env = make_env("proposed", config, artifacts, library=library)
    venv = make_vec_env("proposed", 1, 11, config, artifacts, library=library, monitor=False)
    env.np_random = stream(env_streams(11, 1)[0])  # the vector env's env 0 of seed 11
    obs_single, _ = env.reset()
    obs_vec = venv.reset()
    np.testing.assert_array_equal(obs_single, obs_vec[0])
    rng = np.random.default_rng(0)
    for _ in range(40):
        u = rng.normal(0, 0.3, 28).astype(np.float32)
        o, r, terminated, truncated, info = env.step(u)
        ov, rv, dv, iv = venv.step(u[None])
        if terminated or truncated:
            np.testing.assert_array_equal(o, iv[0]["terminal_observation"])
            break
        np.testing.assert_array_equal(o, ov[0])
        assert np.isclose(r, rv[0], rtol=1e-6) and info["mu_hat"] == iv[0]["mu_hat"]


def test_the_clip_end_is_an_observed_terminal_not_a_failure(smoke, library):
    """The last step of a clip: terminated (time_left is observed, so no bootstrap), not truncated,
    no terminal penalty, no termination reason, survived; time_left counts the steps exactly."""
    config, artifacts = smoke
    rto = pd.read_parquet(artifacts.root / "results/rto/rollouts.parquet")
    row = rto[rto.clip_id.isin(library.clip_ids) & rto.success].iloc[0]
    env = make_env("proposed", config, artifacts, library=library)
    env.reset(options={"clip_id": row.clip_id, "scene_index": int(row.scene_index), "start_frame": 0})
    frames = env.episode.frames
    obs, _ = env.reset(options={"clip_id": row.clip_id, "scene_index": int(row.scene_index), "start_frame": frames - 6})
    time_left = layout_slices(observation_layout(env_config(config).env, True))["time_left"]
    steps = 0
    while True:
        assert round(float(obs[time_left][0]) * frames) == 6 - steps  # steps left, observed
        obs, reward, terminated, truncated, info = env.step(np.zeros(28, np.float32))
        steps += 1
        if terminated or truncated:
            break
        assert not info["clip_end"]
    assert steps == 6 and terminated and not truncated
    assert info["clip_end"] and info["termination"] is None and reward > -2.0  # no P_term
    assert info["episode_summary"]["survived"] and "success" not in info["episode_summary"]
    table = run_episodes(make_batch("proposed", 1, config, artifacts, library=library), zero_policy,
                         [{"clip_id": row.clip_id, "scene_index": int(row.scene_index), "start_frame": frames - 6}])
    assert table.survived.tolist() == [True] and table.termination.tolist() == ["none"] and table.steps.tolist() == [6]


def test_seeded_resets_are_reproducible(smoke, library):
    config, artifacts = smoke
    runs = []
    for _ in range(2):
        env = make_env("proposed", config, artifacts, library=library, max_start_frame=60)
        rng = np.random.default_rng(5)
        trace = []
        for episode in range(3):
            obs, info = env.reset(seed=7 if episode == 0 else None)
            trace.append((info["clip_id"], info["start_frame"], info["payload_kg"], obs.copy()))
            for _ in range(15):
                obs, reward, terminated, truncated, _ = env.step(rng.normal(0, 0.5, 28))
                trace.append(reward)
                if terminated or truncated:
                    break
        runs.append(trace)
    for a, b in zip(*runs):
        if isinstance(a, tuple):
            assert a[:3] == b[:3] and np.array_equal(a[3], b[3])
        else:
            assert a == b
    starts = [t[1] for t in runs[0] if isinstance(t, tuple)]
    assert all(0 <= s <= 60 for s in starts)


def test_random_episodes_are_finite_and_pay_the_terminal_penalty_once(smoke, library):
    """1000 random-action episodes over every category: finite observations and rewards; the
    terminal penalty on exactly the step of a safety termination, never at the clip's end, which
    is a terminal too (time_left is observed: no bootstrap), never a truncation, never a failure."""
    config, artifacts = smoke
    venv = make_vec_env("proposed", 16, 0, config, artifacts, library=library, monitor=False)
    penalty = env_config(config).reward.terminal_penalty
    obs = venv.reset()
    rng = np.random.default_rng(1)
    episodes = terminated_count = clip_end_count = 0
    categories = set()
    scale = np.where(np.arange(16) < 12, 2.0, 0.05)[:, None]  # most envs fall fast; 4 explore gently to the clip's end
    while episodes < 1000:
        obs, rewards, dones, infos = venv.step((rng.normal(size=(16, 28)) * scale).astype(np.float32))
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
        for i in range(16):
            terminated = infos[i]["termination"] is not None
            assert not (terminated and infos[i]["clip_end"])
            if terminated:
                assert rewards[i] <= -penalty and rewards[i] > -penalty - 2.0
            else:
                assert -2.0 < rewards[i] <= 0.0
            assert not infos[i]["TimeLimit.truncated"]  # SB3 bootstraps only through these: never here
            assert dones[i] == (terminated or infos[i]["clip_end"])
            if dones[i]:
                episodes += 1
                terminated_count += terminated
                clip_end_count += infos[i]["clip_end"]
                summary = infos[i]["episode_summary"]
                assert summary["survived"] == (not terminated) and summary["termination"] == infos[i]["termination"]
                assert np.isfinite(infos[i]["terminal_observation"]).all()
                categories.add(venv.reset_infos[i]["category"])
    assert terminated_count > 500 and clip_end_count > 0
    assert categories == set(library.index.category)


def test_actions_are_bounded_residuals_within_the_joint_range(smoke, library):
    config, artifacts = smoke
    env = make_env("proposed", config, artifacts, library=library, residual_filter=0.0)
    env.reset(seed=0)
    bounds = env.batch.bounds
    _, _, _, _, info = env.step(np.full(28, 100.0, dtype=np.float32))  # clipped to the Box, then tanh
    np.testing.assert_allclose(env.batch.residual[0], bounds * np.tanh(3.0))
    ctrl = env.executor.data.ctrl
    model = env.executor.model
    assert (ctrl >= model.actuator_ctrlrange[:, 0] - 1e-12).all() and (ctrl <= model.actuator_ctrlrange[:, 1] + 1e-12).all()
    assert info["residual_abs_mean_rad"] <= bounds.max()


def test_the_residual_filter_low_passes_the_applied_residual(smoke, library):
    config, artifacts = smoke
    env = make_env("proposed", config, artifacts, library=library, residual_filter=0.8)
    env.reset(seed=0, options={"clip_id": library.clip_ids[0], "scene_index": 0})
    u = np.full(28, 0.5, dtype=np.float32)
    env.step(u)
    first = env.batch.residual[0].copy()
    env.step(u)
    target = env.batch.bounds * np.tanh(0.5)
    np.testing.assert_allclose(first, 0.2 * target)
    np.testing.assert_allclose(env.batch.residual[0], 0.8 * first + 0.2 * target)


def test_methods_are_switches(smoke, library):
    config, artifacts = smoke
    spo = make_env("spo", config, artifacts, library=library)
    proposed = make_env("proposed", config, artifacts, library=library)
    no_subject = make_env("no_subject", config, artifacts, library=library)
    assert no_subject.observation_space.shape[0] == proposed.observation_space.shape[0] - (len(SUBJECT_FIELDS) + 1)
    late = 10**7  # past the curriculum's last point: the risk weight is on
    for env in (spo, proposed):
        env.set_timestep(late)
    assert spo.batch.weights["risk"] == 0.0 and proposed.batch.weights["risk"] > 0.0
    assert proposed.batch.method.alpha_tail == 1.0 and make_env("ppo", config, artifacts, library=library).batch.method.alpha_tail == 0.0
    options = {"clip_id": library.clip_ids[0], "scene_index": 0}
    spo.reset(options=options)
    proposed.reset(options=options)
    _, r_spo, *_ , i_spo = spo.step(np.zeros(28, np.float32))
    _, r_prop, *_, i_prop = proposed.step(np.zeros(28, np.float32))
    assert i_spo["mu_hat"] == i_prop["mu_hat"] and i_spo["rho_hat"] == i_prop["rho_hat"]  # same state, same student
    assert i_spo["reward_terms"]["risk"] == -i_spo["mu_hat"]  # spo's alpha_tail is 0 (its weight is 0 anyway)
    assert np.isclose(i_prop["reward_terms"]["risk"], -(i_prop["mu_hat"] + i_prop["rho_hat"]))
    assert np.isclose(r_spo - r_prop, -proposed.batch.weights["risk"] * i_prop["reward_terms"]["risk"]
                      + sum((spo.batch.weights[k] - proposed.batch.weights[k]) * i_spo["reward_terms"][k]
                            for k in ("task", "smooth", "energy", "physics")))
    bad = {**config, "rl": {**config["rl"], "methods": {"x": {"risk": True, "tail": 1.0}}}}
    with pytest.raises(ConfigError, match="rl.methods.x: unknown switches"):
        env_config(bad)


def test_the_curriculum_reaches_the_envs_through_the_wrappers(smoke, library):
    from stable_baselines3.common.vec_env import VecNormalize

    config, artifacts = smoke
    venv = VecNormalize(make_vec_env("proposed", 2, 0, config, artifacts, library=library), norm_obs=False)
    base = venv.unwrapped
    assert isinstance(base, CorrectionVecEnv)
    venv.set_timestep(0)
    assert base.batch.weights["risk"] == 0.0
    venv.env_method("set_timestep", 10**7)
    assert base.batch.weights == {k: v for k, v in env_config(config).curriculum.points[-1].weights.items()}


def test_observation_statistics_carry_their_layout(smoke):
    config, artifacts = smoke
    stats = ObservationStats.load(artifacts.observation_stats)
    cfg = env_config(config)
    layout = observation_layout(cfg.env, subject=True)
    assert stats.layout == layout and stats.frames > 1000
    assert (stats.std > 0).all()
    slices = layout_slices(layout)
    assert (stats.mean[slices["residual"]] == 0).all() and (stats.std[slices["phase"]] == 1).all()
    other = observation_layout(env_config(config, snippet_offsets=(1, 3)).env, subject=True)
    with pytest.raises(ObservationLayoutMismatch, match="snippet"):
        stats.select(other)


def test_sb3_ppo_trains_on_the_vector_env(smoke, library, tmp_path):
    """A few PPO iterations with the history encoder: runs, saves and loads."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from ergorl.rl.callbacks import CurriculumCallback
    from ergorl.rl.policy import HistoryEncoder, policy_kwargs

    torch.set_num_threads(1)
    config, artifacts = smoke
    venv = VecNormalize(make_vec_env("proposed", 4, 0, config, artifacts, library=library), norm_obs=False,
                        clip_reward=1e6)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu",
                policy_kwargs=policy_kwargs(32, [64, 64], -2.5))
    assert isinstance(model.policy.features_extractor, HistoryEncoder)
    model.learn(512, callback=CurriculumCallback())
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    obs = venv.reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    assert abs(float(torch.exp(model.policy.log_std.detach()).mean()) - np.exp(-2.5)) < 0.05


def test_the_static_offset_policy_applies_the_offsets_through_the_filter(smoke, library, tmp_path):
    """SO's policy inverts the residual filter: the applied residual is the clip's offset at the
    targeted frame (inside the bounds), step after step."""
    from ergorl.rl.static_targets import StaticOffsetPolicy
    from ergorl.sim.tables import JOINT_NAMES
    from ergorl.static_optimisation.files import load_offsets, write_offsets

    config, artifacts = smoke
    batch = make_batch("proposed", 2, config, artifacts, library=library, risk=False)
    frames = 240
    t = np.arange(frames)[:, None] / frames
    smooth = (0.5 * batch.bounds * np.sin(np.pi * t)).astype(np.float32)  # from 0, inside the bounds
    clip = library.clip_ids[0]
    write_offsets(tmp_path / "offsets.npz", {c: smooth if c == clip else np.zeros_like(smooth) for c in library.clip_ids},
                  JOINT_NAMES, batch.bounds)
    policy = StaticOffsetPolicy(batch, load_offsets(tmp_path / "offsets.npz"))
    rng = np.random.default_rng(0)
    for i in range(2):
        batch.reset_slot(i, rng, {"clip_id": clip if i == 0 else library.clip_ids[1], "scene_index": 0, "start_frame": 0})
    obs = batch.observe()
    for step in range(20):
        batch.step(policy(obs))
        obs = batch.observe()
        np.testing.assert_allclose(batch.residual[0], smooth[step + 1], atol=1e-5)
        np.testing.assert_allclose(batch.residual[1], 0.0, atol=1e-9)
    plain = StaticOffsetPolicy(batch, load_offsets(tmp_path / "offsets.npz"), invert_filter=False)  # the warm start's
    np.testing.assert_allclose(plain(obs), np.arctanh(plain.desired() / batch.bounds), atol=1e-6)
