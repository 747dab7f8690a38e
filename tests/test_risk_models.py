"""Diffusion teacher, calibration and student on a synthetic risk problem with a known answer."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from ergorl.risk.evaluation import r2_score
from ergorl.risk.features import FeatureSpec, FeatureSpecMismatch, to_unit
from ergorl.risk.models import Calibration, RiskTeacher, load_student, load_teacher
from ergorl.risk.training import calibrate_teacher, distill_student, train_teacher

SPEC = FeatureSpec(window_frames=32, stride=8, coupling=1, control_dt_s=1 / 30, tail_threshold=0.8,
                   lumbar_action_limit_n=3400.0, lumbar_limit_n=6400.0, feature_names=tuple(f"x{i}" for i in range(5)))
TEACHER = {"hidden": 64, "layers": 2, "diffusion_steps": 40, "epochs": 150, "batch_size": 128, "lr": 3e-3,
           "label_noise_reba": 0.0}
STUDENT = {"hidden": 32, "layers": 2, "epochs": 80, "lr": 5e-3}


def synthetic_windows(path, n: int = 1600, seed: int = 0) -> dict[str, np.ndarray]:
    """Risk = 7 + 3 x0 (REBA-like units) plus noise whose SD is 0.3 where x1 < 0 and 1.5 where x1 > 0."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 5)).astype(np.float32)
    sd = np.where(x[:, 1] > 0, 1.5, 0.3)
    risk = np.clip(7.0 + 3.0 * x[:, 0] + sd * rng.normal(size=n), 1, 15)
    split = np.where(np.arange(n) % 4 == 0, "val", "train")
    arrays = {"X": x, "rule_risk": risk, "rule_u": to_unit(risk), "split": split, "clean_u": to_unit(7.0 + 3.0 * x[:, 0]),
              "sd": sd, "feature_spec": np.array(SPEC.to_json())}
    np.savez(path, **arrays)
    return arrays


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("risk")
    windows = synthetic_windows(d / "windows.npz")
    history = train_teacher(d / "windows.npz", d / "teacher.pt", TEACHER, seed=0)
    calibrate_teacher(d / "teacher.pt", d / "windows.npz", d / "calibration.json", samples=4, seed=0)
    distill_student(d / "teacher.pt", d / "calibration.json", d / "windows.npz", d / "student.pt", d / "targets.npz",
                    samples=8, config=STUDENT, seed=0)
    return d, windows, history


def test_teacher_learns_the_conditional_distribution(trained):
    d, w, history = trained
    assert history["loss"][-1] < history["loss"][0]
    teacher = load_teacher(d / "teacher.pt", SPEC, calibration=None)  # raw REBA-like scale
    val = w["split"] == "val"
    raw = teacher.sample_raw(w["X"][val], 32, torch.Generator().manual_seed(1))
    assert r2_score(raw.mean(1), 7.0 + 3.0 * w["X"][val, 0]) > 0.9
    spread = raw.std(1)
    noisy, quiet = w["sd"][val] > 1.0, w["sd"][val] < 1.0
    assert spread[noisy].mean() > 2.0 * spread[quiet].mean()  # it learned the heteroscedastic noise
    assert 1.0 < spread[noisy].mean() < 1.8 and spread[quiet].mean() < 0.6


def test_calibration_is_monotone_in_unit_range_and_round_trips(trained, tmp_path):
    d, _, _ = trained
    cal = Calibration.load(d / "calibration.json")
    grid = np.linspace(-10, 30, 4001)
    u = cal(grid)
    assert np.all(np.diff(u) >= -1e-12) and u.min() >= 0 and u.max() <= 1
    assert u[0] < 0.2 < 0.6 < u[-1]
    cal.save(tmp_path / "c.json")
    assert Calibration.load(tmp_path / "c.json") == cal
    assert json.loads((tmp_path / "c.json").read_text())["fitted_on"] == cal.fitted_on > 0
    with pytest.raises(ValueError, match="knots"):
        Calibration((1.0, 1.0), (0.1, 0.2))
    with pytest.raises(ValueError, match="knots"):
        Calibration((1.0, 2.0), (0.5, 0.2))


def test_calibration_recovers_a_known_monotone_map():
    rng = np.random.default_rng(0)
    raw = rng.uniform(0, 10, 5000)
    target = 1 / (1 + np.exp(-(raw - 5))) + rng.normal(0, 0.02, raw.size)
    cal = Calibration.fit(raw, np.clip(target, 0, 1), method="isotonic")
    grid = np.linspace(0.5, 9.5, 50)
    assert cal(grid) == pytest.approx(1 / (1 + np.exp(-(grid - 5))), abs=0.03)


def test_teacher_api_shapes_and_tail(trained):
    d, w, _ = trained
    teacher = load_teacher(d / "teacher.pt", SPEC)  # picks up calibration.json next to it
    assert teacher.calibration is not None
    x = w["X"][:16]
    u = teacher.sample(x, 8)
    assert u.shape == (16, 8) and u.min() >= 0 and u.max() <= 1
    mu, rho = teacher.stats(x, 8, torch.Generator().manual_seed(0))
    assert mu.shape == rho.shape == (16,) and set(np.unique(rho * 8)) <= set(range(9))
    high, low = w["X"][:, 0] > 1.5, w["X"][:, 0] < -1.0
    _, rho_high = teacher.stats(w["X"][high][:64], 16)
    _, rho_low = teacher.stats(w["X"][low][:64], 16)
    assert rho_high.mean() > 0.3 > 0.01 > rho_low.mean()
    assert RiskTeacher.reba_scale(np.array([0.0, 1.0])) == pytest.approx([1.0, 15.0])


def test_sampling_is_seeded_and_ddim_works(trained):
    d, w, _ = trained
    teacher = load_teacher(d / "teacher.pt", SPEC)
    x = w["X"][:8]
    a = teacher.sample_raw(x, 4, torch.Generator().manual_seed(3))
    b = teacher.sample_raw(x, 4, torch.Generator().manual_seed(3))
    assert np.array_equal(a, b)
    teacher.config = type(teacher.config)(**{**teacher.config.__dict__, "sampler": "ddim", "ddim_steps": 10})
    ddim = teacher.sample_raw(x, 32, torch.Generator().manual_seed(3))
    ddpm = load_teacher(d / "teacher.pt", SPEC).sample_raw(x, 32, torch.Generator().manual_seed(3))
    assert np.abs(ddim.mean(1) - ddpm.mean(1)).max() < 1.0  # same conditional mean, a few REBA tenths apart


def test_student_matches_the_teacher_on_held_out_windows(trained):
    d, w, _ = trained
    student = load_student(d / "student.pt", SPEC)
    teacher = load_teacher(d / "teacher.pt", SPEC)
    val = w["split"] == "val"
    mu, rho = teacher.stats(w["X"][val], 64, torch.Generator().manual_seed(2))
    mu_hat, rho_hat = student.predict(w["X"][val])
    assert isinstance(mu_hat, np.ndarray) and mu_hat.shape == (val.sum(),)
    assert r2_score(mu_hat, mu) > 0.9
    assert np.abs(rho_hat - rho).mean() < 0.08
    with np.load(d / "targets.npz") as targets:
        assert targets["mu"].shape == (len(w["X"]),) and int(targets["samples"]) == 8


def test_training_is_reproducible(trained, tmp_path):
    d, _, _ = trained
    train_teacher(d / "windows.npz", tmp_path / "again.pt", {**TEACHER, "epochs": 3}, seed=0)
    train_teacher(d / "windows.npz", tmp_path / "again2.pt", {**TEACHER, "epochs": 3}, seed=0)
    a = torch.load(tmp_path / "again.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "again2.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_bad_files_and_inputs_get_clear_errors(trained, tmp_path):
    d, _, _ = trained
    with pytest.raises(FileNotFoundError, match="risk rules"):
        load_teacher(tmp_path / "missing.pt", SPEC)
    with pytest.raises(ValueError, match="not a risk student"):
        load_student(d / "teacher.pt", SPEC)
    with pytest.raises(ValueError, match=r"features must be \(batch, 5\)"):
        load_student(d / "student.pt", SPEC).predict(np.zeros((3, 4)))
    with pytest.raises(FileNotFoundError, match="risk_windows"):
        train_teacher(tmp_path / "none.npz", tmp_path / "t.pt", TEACHER, 0)


def test_models_record_their_feature_spec_and_refuse_another(trained):
    d, _, _ = trained
    assert load_student(d / "student.pt", None).spec == SPEC and load_teacher(d / "teacher.pt", None).spec == SPEC
    other_h = FeatureSpec(**{**SPEC.to_dict(), "window_frames": 16})
    with pytest.raises(FeatureSpecMismatch, match=r"student.pt.*window_frames: 32 in the file, 16 expected"):
        load_student(d / "student.pt", other_h)
    other_names = FeatureSpec(**{**SPEC.to_dict(), "feature_names": [f"y{i}" for i in range(5)]})
    with pytest.raises(FeatureSpecMismatch, match=r"teacher.pt.*feature_names"):
        load_teacher(d / "teacher.pt", other_names)
    blob = torch.load(d / "student.pt", weights_only=True)
    del blob["feature_spec"]
    torch.save(blob, d / "old_student.pt")
    with pytest.raises(FeatureSpecMismatch, match="older version"):
        load_student(d / "old_student.pt", SPEC)


def test_quantile_calibration_keeps_the_tail_isotonic_shrinks_it():
    """An ideal teacher samples rule + N(0, 1): quantile mapping onto the noisy labels keeps the
    fraction of samples beyond u = 0.8 (the true tail); E[u | raw] (isotonic) pulls it in."""
    rng = np.random.default_rng(0)
    rule = rng.uniform(3, 12, 4000)
    raw = rule[:, None] + rng.normal(0, 1, (4000, 8))
    noisy = rule[:, None] + rng.normal(0, 1, (4000, 8))
    true_tail = float((to_unit(noisy) >= 0.8).mean())
    quantile = Calibration.fit(raw, to_unit(noisy), method="quantile")
    isotonic = Calibration.fit(raw, np.repeat(to_unit(rule)[:, None], 8, axis=1), method="isotonic")
    assert float((quantile(raw) >= 0.8).mean()) == pytest.approx(true_tail, abs=0.01)
    assert float((isotonic(raw) >= 0.8).mean()) < 0.7 * true_tail
    assert quantile.method == "quantile" and isotonic.method == "isotonic"
    with pytest.raises(ValueError, match="method"):
        Calibration.fit(raw, to_unit(noisy), method="platt")
    with pytest.raises(ValueError, match="all equal"):
        Calibration.fit(np.ones(10), np.linspace(0, 1, 10))
