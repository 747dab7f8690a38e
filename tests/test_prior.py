"""The motion prior: training pairs, the diffusion model and its head, the file contract, and
(on the smoke workflow's results) its evaluation against the baselines."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ergorl.prior.data import FRAME_SIZE, N_JOINTS, reference_pairs, rollout_pairs, windows
from ergorl.prior.evaluation import constant_velocity, gaussian_nll
from ergorl.prior.model import MotionPrior, PriorArchitecture, PriorSpec, PriorSpecMismatch, load_prior
from ergorl.prior.training import PriorTraining, augment, minibatch_fit, prior_settings
from ergorl.errors import ConfigError

SMALL = PriorArchitecture(hidden=64, layers=2, cond_hidden=64, diffusion_steps=50, ddim_steps=10, head_hidden=64,
                          head_layers=1)


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


@given(st.integers(1, 12), st.integers(1, 20))
@settings(max_examples=30, deadline=None)
def test_windows_end_at_each_row_and_pad_with_the_first(h, t):
    frames = np.arange(t * 2, dtype=float).reshape(t, 2) + 1.0
    first = np.array([-1.0, -2.0])
    out = windows(frames, first, h)
    assert out.shape == (t, h, 2)
    for i in range(t):
        np.testing.assert_array_equal(out[i, -1], frames[i])
        for k in range(h):
            j = i - (h - 1 - k)
            np.testing.assert_array_equal(out[i, k], frames[j] if j >= 0 else first)


def _qpos(t: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = np.zeros((t, 7 + N_JOINTS))
    q[:, 2] = 0.9 + 0.01 * rng.standard_normal(t)
    q[:, 7:] = np.cumsum(0.01 * rng.standard_normal((t, N_JOINTS)), axis=0)
    return q


def test_reference_pairs_predict_the_next_frame():
    q = _qpos(20)
    pairs = reference_pairs(q, 4, "c")
    assert pairs.history.shape == (19, 4, FRAME_SIZE) and pairs.target.shape == (19, N_JOINTS)
    np.testing.assert_allclose(pairs.history[5, -1, 1:], q[5, 7:], atol=1e-6)
    np.testing.assert_allclose(pairs.history[5, -1, 0], q[5, 2], atol=1e-6)
    np.testing.assert_allclose(pairs.target[5], q[6, 7:], atol=1e-6)
    np.testing.assert_allclose(pairs.history[0, 0, 1:], q[0, 7:], atol=1e-6)  # padded with frame 0


def test_rollout_pairs_align_the_realised_state_with_the_next_command_and_stop_at_nan():
    q = _qpos(12)
    rng = np.random.default_rng(1)
    episode = {"joint_angles": rng.standard_normal((12, N_JOINTS)), "targets": rng.standard_normal((12, N_JOINTS)),
               "pelvis_position": rng.standard_normal((12, 3))}
    pairs = rollout_pairs(q, episode, 12, 3, "c")
    # pair j: the state before step j (row j - 1, or the reference's frame 0), the target of step j
    assert len(pairs) == 12
    np.testing.assert_allclose(pairs.history[0, -1, 1:], q[0, 7:], atol=1e-6)
    np.testing.assert_allclose(pairs.target[0], episode["targets"][0], atol=1e-6)
    np.testing.assert_allclose(pairs.history[4, -1, 1:], episode["joint_angles"][3], atol=1e-6)
    np.testing.assert_allclose(pairs.history[4, -1, 0], episode["pelvis_position"][3, 2], atol=1e-6)
    np.testing.assert_allclose(pairs.target[4], episode["targets"][4], atol=1e-6)
    episode["joint_angles"][6] = np.nan
    assert len(rollout_pairs(q, episode, 12, 3, "c")) == 7  # states up to row 5 are finite: steps 0..6
    assert len(rollout_pairs(q, episode, 5, 3, "c")) == 5  # only the recorded steps


def test_augmentation_shifts_history_and_target_together():
    h = torch.zeros(64, 4, FRAME_SIZE)
    y = torch.zeros(64, N_JOINTS)
    s = PriorTraining(offset_rad=0.1, jitter_rad=0.0)
    h2, y2 = augment(h, y, s, torch.Generator().manual_seed(0))
    torch.testing.assert_close(h2[:, -1, 1:], y2)  # a constant offset: the same motion elsewhere
    assert float(y2.std()) == pytest.approx(0.1, rel=0.2)
    assert torch.all(h2[..., 0] == 0)  # pelvis height untouched


def _jitter_motion(t: int, seed: int) -> np.ndarray:
    """A held pose with i.i.d. jitter of 0.05 rad per frame: the best next target is the pose
    itself (RMSE 0.05), constant velocity doubles the jitter (RMSE 0.05 * sqrt(6))."""
    rng = np.random.default_rng(seed)
    q = np.zeros((t, 7 + N_JOINTS))
    q[:, 2] = 0.9
    q[:, 7:] = np.linspace(-0.5, 0.5, N_JOINTS)[None] + 0.05 * rng.standard_normal((t, N_JOINTS))
    return q


def _fit_small(seed: int = 0) -> MotionPrior:
    pairs = reference_pairs(_jitter_motion(2000, seed), 8, "jitter")
    history, target = torch.from_numpy(pairs.history), torch.from_numpy(pairs.target)
    torch.manual_seed(seed)
    prior = MotionPrior(PriorSpec(history_frames=8), SMALL)
    prior.fit_scaling(history, target)
    g = torch.Generator().manual_seed(seed)
    run = PriorTraining(epochs=40, batch_size=128, lr=3e-3, offset_rad=0.0, jitter_rad=0.0)
    minibatch_fit(list(prior.denoiser.parameters()), len(pairs), run.epochs, run, g, "test",
                  lambda idx: prior.diffusion_loss(history[idx], target[idx], g))
    return prior.eval()


def test_a_trained_prior_beats_constant_velocity_and_is_seeded():
    prior = _fit_small()
    pairs = reference_pairs(_jitter_motion(300, seed=9), 8, "held-out")
    history, truth = torch.from_numpy(pairs.history[10:]), torch.from_numpy(pairs.target[10:])
    a = prior.sample(history, 8, torch.Generator().manual_seed(5))
    b = prior.sample(history, 8, torch.Generator().manual_seed(5))
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    err_prior = float(torch.sqrt(torch.mean((a.mean(1) - truth) ** 2)))
    err_cv = float(torch.sqrt(torch.mean((constant_velocity(history) - truth) ** 2)))
    assert err_cv == pytest.approx(0.05 * 6 ** 0.5, rel=0.1)
    assert err_prior < 0.8 * err_cv  # measured 0.09 against 0.12 (the floor: 0.053 with 8 samples)
    spread = float(a.std(1).mean())
    assert 0.03 < spread < 0.12  # samples spread like the jitter (0.05), not collapsed


def test_the_head_distils_the_samples_and_respects_its_floor():
    prior = _fit_small()
    history = torch.from_numpy(reference_pairs(_jitter_motion(1000, seed=3), 8, "x").history)
    samples = prior.sample(history, 16, torch.Generator().manual_seed(0))
    run = PriorTraining(epochs=40, batch_size=128, lr=3e-3)
    minibatch_fit(list(prior.head.parameters()), len(history), run.epochs, run, torch.Generator().manual_seed(0),
                  "head", lambda idx: prior.head_loss(history[idx], samples[idx]))
    with torch.no_grad():
        mean, std = prior.gaussian(history)
    assert torch.all(std >= SMALL.sigma_floor_rad)
    fresh = prior.sample(history, 64, torch.Generator().manual_seed(1))
    head_error = float(torch.mean(torch.abs(mean - fresh.mean(1))))
    stay_error = float(torch.mean(torch.abs(history[:, -1, 1:] - fresh.mean(1))))
    assert head_error < 0.6 * stay_error  # nearer the samples' mean than "stay where you are"
    assert float(std.mean()) == pytest.approx(float(fresh.std(1).mean()), rel=0.3)  # moment-matched spread


def test_the_file_records_its_spec_and_refuses_another(tmp_path):
    prior = MotionPrior(PriorSpec(history_frames=8), SMALL)
    prior.save(tmp_path / "prior.pt", {"note": 1})
    loaded = load_prior(tmp_path / "prior.pt", PriorSpec(history_frames=8))
    for a, b in zip(prior.state_dict().values(), loaded.state_dict().values()):
        torch.testing.assert_close(a, b)
    with pytest.raises(PriorSpecMismatch, match="history_frames: 8 in the file, 32 expected"):
        load_prior(tmp_path / "prior.pt", PriorSpec(history_frames=32))
    with pytest.raises(FileNotFoundError, match="train_prior"):
        load_prior(tmp_path / "missing.pt")
    torch.save({"kind": "risk_teacher"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a motion prior"):
        load_prior(tmp_path / "other.pt")


def test_settings_flatten_the_config_and_name_unknown_keys():
    arch, run = prior_settings({"hidden": 64, "augment": {"offset_rad": 0.1}, "head": {"samples": 4, "hidden": 8,
                                                                                       "sigma_floor_rad": 0.01}})
    assert arch.hidden == 64 and arch.head_hidden == 8 and arch.sigma_floor_rad == 0.01
    assert run.offset_rad == 0.1 and run.head_samples == 4
    with pytest.raises(ConfigError, match="wings"):
        prior_settings({"wings": 2})


def test_gaussian_nll_matches_torch():
    truth, mean, std = torch.randn(10, 3), torch.randn(10, 3), torch.rand(10, 3) + 0.1
    expected = -torch.distributions.Normal(mean, std).log_prob(truth).mean()
    assert gaussian_nll(truth, mean, std) == pytest.approx(float(expected), rel=1e-5)


@pytest.mark.slow
def test_smoke_prior_is_evaluated_against_the_baselines_and_samples_stay_in_range(smoke_workdir):
    """Smoke data (3 subjects, 10k pairs) is too small for the prior to beat constant velocity's
    RMSE on a held-out subject (measured 0.030 against 0.022 rad; on the default: 0.026 against
    0.029, README); its likelihood is far better (NLL about -0.2 against 4.6 nats per joint)."""
    report = json.loads((smoke_workdir / "results/prior/eval.json").read_text())
    models = report["models"]
    assert set(models) == {"constant_velocity", "gaussian_mlp", "diffusion", "gaussian_head"}
    assert report["diffusion_beats_constant_velocity"] == (models["diffusion"]["rmse_rad"]
                                                           < models["constant_velocity"]["rmse_rad"])
    assert models["diffusion"]["nll_per_joint"] < models["constant_velocity"]["nll_per_joint"] - 1.0
    assert models["diffusion"]["rmse_rad"] < 2.0 * models["constant_velocity"]["rmse_rad"]
    assert report["samples_in_joint_range"] > 0.99
    assert report["val_rto_pairs"] > 0 and report["val_pairs"] > report["val_rto_pairs"]
    assert (smoke_workdir / "results/figures/prior_continuations.png").stat().st_size > 10_000
    prior = load_prior(smoke_workdir / "results/prior/prior.pt", PriorSpec(history_frames=32))
    assert prior.spec.joint_names[0] and len(prior.spec.joint_names) == N_JOINTS
