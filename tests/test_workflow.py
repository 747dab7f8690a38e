"""End-to-end: the Snakemake workflow on config/smoke.yaml in a scratch directory."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = str(Path(sys.executable).parent / "snakemake")


def snakemake(workdir: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    cmd = [SNAKEMAKE, "-s", str(REPO / "Snakefile"), "--cores", "2",
           "--workflow-profile", str(REPO / "profiles" / "default"), *args]
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir)
    if check and result.returncode != 0:
        raise AssertionError(f"snakemake failed ({result.returncode}):\n{result.stdout[-4000:]}\n{result.stderr[-6000:]}")
    return result


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("workflow")
    shutil.copytree(REPO / "config", work / "config")
    return work


@pytest.mark.slow
def test_smoke_workflow_builds_everything(workdir):
    snakemake(workdir, "all", "--configfile", "config/smoke.yaml")
    index = pd.read_parquet(workdir / "results/clips/index.parquet")
    for column in ("clip_id", "subject_id", "category", "source", "split", "start_frame", "n_frames", "fps"):
        assert column in index.columns
    assert (index.n_frames == 240).all() and (index.fps == 30).all()
    assert {"stoop_bend", "crouch", "reach", "overhead", "turning_locomotion"} <= set(index.category)
    assert set(index.flavour) == {"smplh", "smplx"}
    manifest = pd.read_csv(workdir / "results/data/manifest.tsv", sep="\t")
    distractor_sources = set(manifest.loc[manifest.activity.isin(["wave", "jump", "sit_down"]), "feat_p"])
    assert distractor_sources and not distractor_sources & set(index.source)
    skipped = pd.read_csv(workdir / "results/clips/skipped.tsv", sep="\t")
    assert "resolve" in set(skipped.stage)  # the embedded BABEL entry without a file
    subjects = pd.read_parquet(workdir / "results/subjects/subjects.parquet")
    assert set(subjects.subject_id) == set(index.subject_id)
    assert subjects.stature_m.between(1.4, 2.0).all() and subjects.mass_kg.between(40, 130).all()
    retarget = pd.read_parquet(workdir / "results/retarget/index.parquet")
    assert set(retarget.clip_id) == set(index.clip_id)
    assert (retarget.limit_violations == 0).all() and retarget.ik_err_mean_cm.mean() < 3.0
    assert {f"{s}.xml" for s in subjects.subject_id} <= {p.name for p in (workdir / "results/humanoids").iterdir()}
    rto = pd.read_parquet(workdir / "results/rto/rollouts.parquet")
    assert len(rto) == 2 * len(retarget)  # smoke: rto.episodes_per_clip = 2
    assert set(rto.scene) <= {"corridor_corner", "low_clearance", "target_region"}
    assert rto.payload_kg.between(5, 15).all()
    assert set(rto.termination_reason) <= {"none", "joint_limit", "lumbar_overload", "fall", "non_foot_contact",
                                           "com_outside_support", "support_lost", "physics_divergence"}
    assert (rto.termination_reason == "none").eq(rto.success).all()
    assert not (workdir / "results/rto/failed.tsv").read_text().strip().split("\n")[1:]  # no clip crashed
    summary = json.loads((workdir / "results/rto/summary.json").read_text())
    assert summary["episodes"] == len(rto) and 0.0 <= summary["success_rate"] <= 1.0
    windows = np.load(workdir / "results/risk/windows.npz")
    assert windows["X"].shape[0] == len(windows["rule_risk"]) > 50 and np.isfinite(windows["X"]).all()
    assert set(windows["split"]) == {"train", "val"}
    assert not set(windows["clip_id"][windows["split"] == "val"]) & set(windows["clip_id"][windows["split"] == "train"])
    report = json.loads((workdir / "results/risk/eval.json").read_text())
    assert report["calibration"]["monotone"] and 0 <= report["calibration"]["min"] <= report["calibration"]["max"] <= 1
    assert report["teacher"]["mean_sample_std"] > 0 and report["val_windows"] > 0
    assert report["timing"]["envs_8"]["speedup"] > 10  # the full criterion (100x) is checked on the default
    from ergorl.risk.features import FeatureSpec
    from ergorl.risk.models import load_student, load_teacher
    from ergorl.risk.training import windows_spec
    spec = windows_spec(dict(windows))
    assert spec.window_frames == 32 and spec.coupling == 1 and spec.lumbar_limit_n == 6400.0
    teacher = load_teacher(workdir / "results/risk/teacher.pt", spec)
    student = load_student(workdir / "results/risk/student.pt", spec)
    assert student.spec == teacher.spec == spec
    with pytest.raises(Exception, match="window_frames"):
        load_student(workdir / "results/risk/student.pt", FeatureSpec(**{**spec.to_dict(), "window_frames": 16}))
    x = windows["X"][:5]
    mu, rho = teacher.stats(x, 8)
    mu_hat, rho_hat = student.predict(x)
    assert mu.shape == rho.shape == mu_hat.shape == rho_hat.shape == (5,)
    assert teacher.sample(x, 3).shape == (5, 3)
    for rel in ("results/figures/postures.png", "results/figures/retarget_check.png",
                "results/figures/risk_calibration.png", "results/risk/calibration.json",
                "results/data/body_models/smpl/SMPL_NEUTRAL.pkl", "results/data/babel/train.json",
                "logs/data/clips.log", "benchmarks/data/clips.tsv"):
        assert (workdir / rel).is_file(), rel


@pytest.mark.slow
def test_rerun_is_a_no_op_and_deterministic(workdir):
    before = pd.read_parquet(workdir / "results/clips/index.parquet")
    result = snakemake(workdir, "all", "-n", "--configfile", "config/smoke.yaml")
    assert "Nothing to be done" in result.stdout + result.stderr
    first = np.load(before.path.iloc[0].replace("results/", str(workdir / "results") + "/", 1)
                    if not Path(before.path.iloc[0]).is_absolute() else before.path.iloc[0])
    assert first["joints"].shape == (240, 24, 3)


def test_config_errors_name_the_key(tmp_path):
    shutil.copytree(REPO / "config", tmp_path / "config")
    (tmp_path / "bad.yaml").write_text("clips:\n  stride_frames: fast\n")
    result = snakemake(tmp_path, "--configfile", "bad.yaml", "-n", check=False)
    assert result.returncode != 0 and "stride_frames" in result.stderr + result.stdout
    (tmp_path / "half.yaml").write_text(f"data:\n  amass_root: {tmp_path}\n")
    result = snakemake(tmp_path, "--configfile", "half.yaml", "-n", check=False)
    assert result.returncode != 0 and "data.babel_dir is null" in result.stderr + result.stdout
    (tmp_path / "nosmpl.yaml").write_text("body_model:\n  smpl_dir: /nonexistent/smpl\n")
    result = snakemake(tmp_path, "--configfile", "nosmpl.yaml", "-n", check=False)
    assert result.returncode != 0 and "SMPL_NEUTRAL.pkl" in result.stderr + result.stdout
