"""End-to-end: the Snakemake workflow on config/smoke.yaml in a scratch directory."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import zipfile
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = str(Path(sys.executable).parent / "snakemake")
CHECKOUT = ("Snakefile", "workflow", "src", "config", "profiles")  # what a clone holds that the workflow runs


def fresh_checkout(folder: Path) -> Path:
    """A copy of the workflow and package sources, as a fresh clone would have them."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in CHECKOUT:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, folder / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(source, folder / name)
    return folder


def snakemake(workdir: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Snakemake in ``workdir`` on its own Snakefile; the checkout's own ``src`` is imported."""
    cmd = [SNAKEMAKE, "--cores", "2", "--workflow-profile", "profiles/default", *args]
    env = {**os.environ, "PYTHONPATH": str(workdir / "src")}
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, env=env)
    if check and result.returncode != 0:
        raise AssertionError(f"snakemake failed ({result.returncode}):\n{result.stdout[-4000:]}\n{result.stderr[-6000:]}")
    return result


def scheduled_rules(result: subprocess.CompletedProcess) -> set[str]:
    """The rules of a dry run's plan (its "Job stats" table), without ``all``."""
    out = result.stdout + result.stderr
    if "Nothing to be done" in out:
        return set()
    table = out.split("Job stats:", 1)[1].split("\n\n", 1)[0].splitlines()[3:]
    return {line.split()[0] for line in table if line.split() and line.split()[0] not in ("total", "all")}


@pytest.fixture(scope="module")
def workdir(smoke_workdir) -> Path:
    return smoke_workdir


@pytest.mark.slow
def test_smoke_workflow_builds_everything(workdir):
    index = pd.read_parquet(workdir / "results/clips/index.parquet")
    for column in ("clip_id", "subject_id", "category", "source", "split", "start_frame", "n_frames", "fps"):
        assert column in index.columns
    assert (index.n_frames == 240).all() and (index.fps == 30).all()
    assert {"stoop_bend", "crouch", "reach", "overhead", "turning_locomotion"} <= set(index.category)
    assert set(index.flavour) == {"smplh", "smplx"}
    assert index.demo_load_kg.between(8, 20).all()  # every selected clip is a task carrying its embedded load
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
    assert rto.payload_kg.between(8 * 0.8, 20 * 1.2).all()  # payload_mode demo: the clip's load x U(0.8, 1.2)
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
    for rel in ("results/figures/postures.png", "results/figures/retarget_check.png", "results/figures/rto_terminations.png",
                "results/figures/risk_calibration.png", "results/risk/calibration.json",
                "results/rl/observation_stats.npz", "results/rl/env_spec.json",
                "results/data/body_models/smpl/SMPL_NEUTRAL.pkl", "results/data/babel/train.json",
                "logs/data/clips.log", "benchmarks/data/clips.tsv"):
        assert (workdir / rel).is_file(), rel


@pytest.mark.slow
def test_evaluation_builds_the_papers_tables(workdir):
    """Smoke budgets: every method x seed and RTO on the same initialisations, teacher-scored, into Tables 1-3."""
    init = pd.read_parquet(workdir / "results/eval/initialisations.parquet")
    assert len(init) == 4 * 2 * 2  # smoke: 4 per seed, 2 seeds, val and new_workers (train: tests/test_evaluation.py)
    methods = ("rto", "so", "spo", "ppo", "proposed", "no_subject")
    for split in ("val", "new_workers"):
        for seed in (0, 1):
            played = [pd.read_parquet(workdir / f"results/eval/{m}/seed_{seed}/{split}/episodes.parquet") for m in methods]
            for table in played:  # the same initialisations for every method of a seed
                assert table[["episode", "clip_id", "scene_index"]].equals(played[0][["episode", "clip_id", "scene_index"]])
            expected = init[(init.split == split) & (init.seed == seed)].sort_values("episode")
            assert list(played[0].clip_id) == list(expected.clip_id)
            assert (played[0].residual_rad == 0).all()  # RTO
            assert played[0].mean_risk.between(1, 15).all() and played[0].tail_prob.between(0, 1).all()
    val = init[init.split == "val"].set_index(["seed", "episode"])
    assert not val.loc[0, ["clip_id", "scene_index"]].equals(val.loc[1, ["clip_id", "scene_index"]])  # seeds draw anew
    steps = np.load(workdir / "results/eval/proposed/seed_0/val/steps.npz")
    episodes = pd.read_parquet(workdir / "results/eval/proposed/seed_0/val/episodes.parquet")
    assert len(steps["episode"]) == episodes.steps.sum() and steps["qpos"].shape[1] == 35 and steps["torque"].shape[1] == 28
    assert ((steps["window_mu"] >= 0) & (steps["window_mu"] <= 1)).all() and len(steps["window_mu"]) == episodes.windows.sum()
    summary = json.loads((workdir / "results/eval/proposed/seed_0/val/summary.json").read_text())
    assert summary["settings"]["samples"] == 64 and summary["episodes"] == 4
    table1 = (workdir / "results/tables/table1.md").read_text().splitlines()
    assert [c.strip() for c in table1[0].split("|")[1:-1]] == ["Metrics", "RTO", "SO", "SPO", "PPO", "Proposed"]
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in table1[2:]}
    assert list(rows)[:6] == ["Mean risk", "Tail prob.", "Task error", "Success", "Res. mag.", "Smoothness"]
    assert rows["Smoothness"][0] == "1.00" and rows["Res. mag."][0] == "0.000"
    assert float(rows["Res. mag."][1].split(" ")[0]) > 0  # SO: the static optimisation's offsets, tracked
    assert all(" ± " in c for c in rows["Mean risk"])  # mean ± SD over the 2 smoke seeds
    assert "W/o Subject" in (workdir / "results/tables/table3.md").read_text()
    numbers = pd.read_csv(workdir / "results/tables/table2.csv")
    assert set(numbers.metric) == {"p95_risk", "high_risk"} and set(numbers.method) == {"spo", "ppo", "proposed"}
    assert "| mean risk: Proposed < PPO < SPO < RTO |" in (workdir / "results/tables/paper_comparison.md").read_text()
    assert (workdir / "results/tables/table1.tex").read_text().startswith("\\begin{table}")
    for name in ("risk_distributions", "method_bars", "learning_curves", "before_after", "risk_timeline"):
        assert (workdir / f"results/figures/{name}.png").stat().st_size > 10_000, name


@pytest.mark.slow
def test_new_workers_are_held_out_of_everything_and_get_table4(workdir):
    """evaluation.heldout_subjects (auto: a seeded quarter, 1 of the smoke run's 3 workers): their clips are
    the split new_workers from the clip index on, so no training or validation stage sees them; Table 4
    evaluates every method on them beside the seen workers' val split."""
    from ergorl.data.workers import HeldoutWorkers, choose_heldout

    clips = pd.read_parquet(workdir / "results/clips/index.parquet")
    held = set(choose_heldout(clips.subject_id, HeldoutWorkers(), seed=0))
    assert len(held) == 1 and set(clips.loc[clips.split == "new_workers", "subject_id"]) == held
    assert set(clips.loc[clips.subject_id.isin(held), "split"]) == {"new_workers"}
    assert set(clips.babel_split) == {"train", "val"}
    retarget = pd.read_parquet(workdir / "results/retarget/index.parquet").set_index("clip_id")
    assert (retarget.loc[clips.clip_id, "split"].to_numpy() == clips.split.to_numpy()).all()
    windows = np.load(workdir / "results/risk/windows.npz")
    assert not set(windows["subject_id"]) & held  # risk windows: teacher, calibration, student
    assert json.loads((workdir / "results/risk/windows_summary.json").read_text())["new_worker_clips_left_out"] == \
        int((clips.split == "new_workers").sum())
    seen_train = int(((clips.split == "train")).sum())
    assert json.loads((workdir / "results/rl/env_spec.json").read_text())["statistics"]["clips"] == seen_train
    init = pd.read_parquet(workdir / "results/eval/initialisations.parquet")
    assert set(init.loc[init.split == "new_workers", "subject_id"]) == held
    assert not set(init.loc[init.split == "val", "subject_id"]) & held
    table4 = (workdir / "results/tables/table4_new_workers.md").read_text().splitlines()
    assert [c.strip() for c in table4[0].split("|")[1:-1]] == ["Metrics", "RTO", "SO", "SPO", "PPO", "Proposed", "W/o Subject"]
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in table4[2:]}
    assert list(rows) == [f"{m}: {w}" for m in ("Mean risk", "Tail prob.", "Success")
                          for w in ("new workers", "seen workers", "gap (new − seen)")]
    table1 = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
              for line in (workdir / "results/tables/table1.md").read_text().splitlines()[2:]}
    for metric in ("Mean risk", "Tail prob.", "Success"):  # the seen workers' row is Table 1's
        assert rows[f"{metric}: seen workers"][:5] == table1[metric]
    numbers = pd.read_csv(workdir / "results/tables/table4_new_workers.csv")
    assert set(numbers.workers) == {"new", "seen", "gap"} and (numbers.seeds == 2).all()
    assert set(numbers.method) == {"rto", "so", "spo", "ppo", "proposed", "no_subject"}
    wide = numbers.pivot_table(index=["method", "metric"], columns="workers", values="mean")
    np.testing.assert_allclose(wide["gap"], wide["new"] - wide["seen"], atol=1e-12)
    assert (workdir / "results/tables/table4_new_workers.tex").read_text().startswith("\\begin{table}")


@pytest.mark.slow
def test_rerun_is_a_no_op(workdir):
    result = snakemake(workdir, "all", "-n", "--configfile", "config/smoke.yaml")
    assert "Nothing to be done" in result.stdout + result.stderr


@pytest.fixture(scope="module")
def moved(workdir, tmp_path_factory) -> Path:
    """The finished run copied, metadata and timestamps included, into another folder."""
    target = tmp_path_factory.mktemp("moved") / "elsewhere" / "run"
    shutil.copytree(workdir, target, symlinks=True)  # copy2: keeps mtimes
    return target


@pytest.mark.slow
def test_a_moved_checkout_has_nothing_to_do(moved):
    result = snakemake(moved, "all", "-n", "--configfile", "config/smoke.yaml")
    assert "Nothing to be done" in result.stdout + result.stderr, result.stdout[-3000:]


RISK_RULES = {"risk_windows", "train_teacher", "calibrate_teacher", "distill_student", "evaluate_risk",
              "risk_calibration_figure", "risk_terms_figure"}


@pytest.mark.slow
@pytest.mark.parametrize("module, expected", [
    # imported by risk_windows (the rest of the risk stage follows from its output) and, through the risk
    # features' subject descriptors and feature spec, by observation_stats and the policies; not by the prior
    ("risk/reba.py", RISK_RULES | {"static_optimisation", "observation_stats", "train_policy", "evaluate_policy", "tables", "evaluation_figures",
                                   "new_worker_table"}),
    ("prior/evaluation.py", {"evaluate_prior", "prior_figure"}),
    ("risk/evaluation.py", {"evaluate_risk", "risk_calibration_figure"}),
    ("report/rto_terminations.py", {"rto_terminations_figure"}),
    ("sim/render.py", {"postures", "evaluation_figures"}),
    ("evaluation/tables.py", {"tables", "evaluation_figures", "new_worker_table"}),
    ("evaluation/metrics.py", {"evaluate_policy", "tables", "evaluation_figures", "new_worker_table"}),
    ("data/workers.py", None),  # clips (the new_workers split) and everything after it
    ("data/selection.py", None),  # clips and everything after it, not the embedded generators
])
def test_touching_a_module_reruns_exactly_its_rules(moved, module, expected):
    """An edit (Snakemake compares checksums, so a bare touch is not one) reruns the rules whose
    scripts import the module, directly or not, and what follows from their outputs."""
    path = moved / "src" / "ergorl" / module
    original = path.read_bytes()
    try:
        path.write_bytes(original + b"\n# an edit\n")
        rules = scheduled_rules(snakemake(moved, "all", "-n", "--configfile", "config/smoke.yaml"))
    finally:
        path.write_bytes(original)
    if expected is None:
        assert "clips" in rules and "evaluate_risk" in rules and not rules & {"embedded_smpl", "embedded_dataset"}
    else:
        assert rules == expected


def _comparable(path: Path):
    """A file's content for comparison: arrays, tables, state dicts, parsed json; bytes otherwise."""
    if path.suffix == ".npz":  # each member's .npy bytes (header + data); the zip's own timestamps differ
        with zipfile.ZipFile(path) as archive:
            return {name: archive.read(name) for name in archive.namelist()}
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    if path.suffix == ".pt":
        import torch

        return torch.load(path, weights_only=True)
    if path.suffix == ".zip":  # an SB3 model: its parameters (the archive's data json records wall-clock times)
        import io

        import torch

        with zipfile.ZipFile(path) as archive:
            return {name: torch.load(io.BytesIO(archive.read(name)), weights_only=True)
                    for name in archive.namelist() if name.endswith(".pth")}
    if path.name == "progress.csv":  # SB3's training log without its wall-clock columns (column order varies)
        table = pd.read_csv(path)
        return table[sorted(c for c in table.columns
                            if not c.startswith("time/") or c in ("time/total_timesteps", "time/iterations"))]
    if path.suffix == ".json":
        payload = json.loads(path.read_text())
        payload.pop("timing", None)  # wall-clock measurements (eval.json), machine-dependent by nature
        return payload
    return path.read_bytes()


def result_files(root: Path) -> list[Path]:
    """The result files of a run, relative to it; TensorBoard event files (named and stamped by
    the wall clock) left out."""
    return sorted(p.relative_to(root) for p in (root / "results").rglob("*") if p.is_file()
                  and "tensorboard" not in p.parts)


def _equal(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, pd.DataFrame):
        return a.equals(b)
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)
    if hasattr(a, "shape") and hasattr(a, "dtype"):  # torch tensors
        import torch

        return torch.equal(a, b)
    return a == b


@pytest.mark.slow
def test_a_second_run_elsewhere_is_bit_identical(workdir, tmp_path_factory):
    """Same config, another folder, one core instead of two: every result file equal, weights included."""
    other = fresh_checkout(tmp_path_factory.mktemp("again") / "run")
    snakemake(other, "all", "--configfile", "config/smoke.yaml", "--cores", "1")
    files = result_files(workdir)
    assert len(files) > 50
    assert files == result_files(other)
    differing = [str(f) for f in files if f.suffix != ".png" and not _equal(_comparable(workdir / f), _comparable(other / f))]
    assert not differing, differing


def test_config_errors_name_the_key(tmp_path):
    fresh_checkout(tmp_path)
    (tmp_path / "bad.yaml").write_text("clips:\n  stride_frames: fast\n")
    result = snakemake(tmp_path, "--configfile", "bad.yaml", "-n", check=False)
    assert result.returncode != 0 and "stride_frames" in result.stderr + result.stdout
    (tmp_path / "half.yaml").write_text(f"data:\n  amass_root: {tmp_path}\n")
    result = snakemake(tmp_path, "--configfile", "half.yaml", "-n", check=False)
    assert result.returncode != 0 and "data.babel_dir is null" in result.stderr + result.stdout
    (tmp_path / "nosmpl.yaml").write_text("body_model:\n  smpl_dir: /nonexistent/smpl\n")
    result = snakemake(tmp_path, "--configfile", "nosmpl.yaml", "-n", check=False)
    assert result.returncode != 0 and "SMPL_NEUTRAL.pkl" in result.stderr + result.stdout
    (tmp_path / "range.yaml").write_text("scenes:\n  payload_kg: [15, 5]\n")
    result = snakemake(tmp_path, "--configfile", "range.yaml", "-n", check=False)
    assert result.returncode != 0 and "scenes.payload_kg: [15, 5] has low > high" in result.stderr + result.stdout


@pytest.mark.slow
def test_wrong_data_paths_never_reuse_stale_results(workdir):
    """An empty AMASS folder or a missing overrides TSV is refused before any job, with the key named."""
    empty = workdir / "empty_amass"
    empty.mkdir(exist_ok=True)
    (workdir / "wrong.yaml").write_text(f"data:\n  amass_root: {empty}\n  babel_dir: {workdir / 'results/data/babel'}\n"
                                        f"subjects:\n  overrides_tsv: {workdir / 'nope.tsv'}\n")
    result = snakemake(workdir, "all", "-n", "--configfile", "config/smoke.yaml", "wrong.yaml", check=False)
    out = result.stdout + result.stderr
    assert result.returncode != 0 and "data.amass_root" in out and "subjects.overrides_tsv" in out
    assert "Nothing to be done" not in out


@pytest.mark.slow
def test_switching_the_overrides_file_reruns_the_subjects(workdir):
    table = workdir / "overrides.tsv"
    table.write_text((workdir / "results/data/subject_overrides.tsv").read_text())
    (workdir / "switch.yaml").write_text(f"subjects:\n  overrides_tsv: {table}\n")
    result = snakemake(workdir, "all", "-n", "--configfile", "config/smoke.yaml", "switch.yaml")
    assert "subjects" in scheduled_rules(result)
