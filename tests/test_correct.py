"""``ergorl correct``: a recording through the CLI end to end on the smoke policy, the SMPL export's
round trip through smplx, the advice, and bad inputs.

The end-to-end tests read the smoke workflow's results (the ``smoke_workdir`` session fixture);
``ERGORL_SMOKE_WORKDIR=/path/to/a/finished/smoke/run`` uses that folder instead (local runs).
Outputs go to ``tmp_path``; the workflow's results are only read.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ergorl.cli import main
from ergorl.correct.advice import ClipSteps, advice_lines, signal_spans
from ergorl.correct.inputs import split_clips, validate_subject_fields
from ergorl.errors import DataFormatError
from ergorl.risk.features import N_FEATURES
from ergorl.sim.tables import JOINT_NAMES

VAL_CLIP = "ErgoSynth_S03__S03-squat-pick-03__f00000"  # a held-out (val) crouch clip of a seen worker of the smoke run
SUBJECT = "ErgoSynth_S03"
NEW_WORKER = "ErgoSynth_S01"  # the smoke run's worker held out of everything (evaluation.heldout_subjects: auto)


@pytest.fixture(scope="module")
def workdir(request) -> Path:
    override = os.environ.get("ERGORL_SMOKE_WORKDIR")
    return Path(override) if override else request.getfixturevalue("smoke_workdir")


@pytest.fixture(scope="module")
def val_motion(workdir) -> Path:
    clips = pd.read_parquet(workdir / "results" / "clips" / "index.parquet")
    row = clips.set_index("clip_id").loc[VAL_CLIP]
    assert row["split"] == "val"
    path = Path(row["amass_path"])
    return path if path.is_absolute() else workdir / path


@pytest.fixture(scope="module")
def new_worker_motion(workdir) -> Path:
    """A crouch recording of the worker held out of everything (split new_workers, BABEL's val)."""
    clips = pd.read_parquet(workdir / "results" / "clips" / "index.parquet")
    row = clips.set_index("clip_id").loc[f"{NEW_WORKER}__S01-squat-pick-03__f00000"]
    assert row["split"] == "new_workers" and row["babel_split"] == "val"
    path = Path(row["amass_path"])
    return path if path.is_absolute() else workdir / path


def _run(workdir: Path, *args: str) -> int:
    cwd = os.getcwd()
    os.chdir(workdir)  # the CLI runs in the workflow directory
    try:
        return main(["correct", *map(str, args), "--config", "config/smoke.yaml"])
    finally:
        os.chdir(cwd)


@pytest.fixture(scope="module")
def corrected(workdir, val_motion, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("correct") / "out"
    assert _run(workdir, val_motion, "--subject-id", SUBJECT, "--task", "crouch", "--duration-s", "8", "--out", out) == 0
    return out


@pytest.mark.slow
def test_cli_end_to_end_on_a_val_clip(corrected, workdir):
    assert sorted(p.name for p in corrected.iterdir()) == sorted(
        ["corrected.npz", "corrected_smpl.npz", "report.json", "risk_timeline.png", "comparison.gif", "advice.md",
         "humanoid.xml"])
    assert not list(corrected.parent.glob(".out.partial-*"))
    report = json.loads((corrected / "report.json").read_text())
    assert report["policy"]["method"] == "proposed" and report["category"] == "crouch"
    (clip,) = report["clips"]
    assert clip["clip_id"] == VAL_CLIP and clip["frames"] == 240
    for side in ("original", "corrected"):
        assert 1.0 <= report[side]["mean_risk"] <= 15.0 and 0.0 <= report[side]["tail_prob"] <= 1.0
        assert report[side]["peak_l5s1_n"] > 0
    # the original (u = 0) is the workflow's RTO episode of the same clip and scene: same code, same numbers
    rto = pd.read_parquet(workdir / "results" / "rto" / "rollouts.parquet")
    rto = rto[(rto.clip_id == VAL_CLIP) & (rto.scene_index == 0)].iloc[0]
    assert report["original"]["peak_l5s1_n"] == pytest.approx(rto["peak_l5s1_n"], rel=1e-9)
    assert clip["original"]["survived"] == bool(rto["success"])
    assert clip["original"]["payload_kg"] == pytest.approx(rto["payload_kg"], rel=1e-9)
    assert report["payload_kg"] == [clip["corrected"]["payload_kg"]]
    ik = pd.read_parquet(workdir / "results" / "retarget" / "index.parquet").set_index("clip_id").loc[VAL_CLIP]
    assert clip["retarget_error_cm"]["mean"] == pytest.approx(ik["ik_err_mean_cm"], rel=1e-6)
    arrays = np.load(corrected / "corrected.npz")
    n = len(arrays["step_time_s"])
    assert arrays["step_qpos"].shape == (n, 35) and arrays["step_residual"].shape == (n, len(JOINT_NAMES))
    assert np.all(np.abs(arrays["step_residual"]) <= 0.2 + 1e-6)
    assert np.isfinite(arrays["window_mu"]).all() and arrays["frame_qpos"].shape[0] == arrays["frame_keypoints"].shape[0]
    advice = (corrected / "advice.md").read_text()
    assert "## What the corrected motion changes" in advice and "mean risk" in advice
    assert "**Measured outcome.**" in advice and "seed noise" in advice and "less risk" not in advice


@pytest.mark.slow
def test_smpl_export_round_trips_through_smplx(corrected, workdir):
    """The exported AMASS file loads with the workflow's loader, and its SMPL joints (a real smplx
    forward pass) sit on the humanoid's corrected joint centres within the retargeting error."""
    from ergorl.data.amass import load_amass
    from ergorl.smpl.model import SmplBodyModels
    from ergorl.correct.smpl_export import smpl_keypoints

    motion = load_amass(corrected / "corrected_smpl.npz")
    assert motion.fps == 30.0 and motion.flavour == "smplh" and motion.gender == "male"
    arrays = np.load(corrected / "corrected.npz")
    keypoints = arrays["frame_keypoints"]
    assert motion.n_frames == len(keypoints)
    joints = SmplBodyModels(workdir / "results" / "data" / "body_models" / "smpl").joints(motion)
    error = np.linalg.norm(smpl_keypoints(joints) - keypoints, axis=-1)
    report = json.loads((corrected / "report.json").read_text())
    ik = report["clips"][0]["retarget_error_cm"]
    assert error.mean() * 100 <= ik["mean"] + 0.5, (error.mean(), ik)
    assert np.percentile(error, 95) * 100 <= ik["p95"] + 1.0
    assert error.max() * 100 <= max(ik["max"] + 2.0, 5.0)
    assert report["smpl_export_error_cm"]["mean"] == pytest.approx(error.mean() * 100, abs=0.01)
    with np.load(corrected / "corrected_smpl.npz") as npz:  # the AMASS SMPL+H keys
        assert {"poses", "trans", "betas", "gender", "mocap_framerate", "dmpls"} <= set(npz.files)
        assert npz["poses"].shape == (motion.n_frames, 156)


@pytest.mark.slow
def test_smplx_recording_with_a_subject_file(workdir, tmp_path):
    """A held-out SMPL-X recording, the subject from a YAML file, the category inferred, a given
    load and a time span: an SMPL-X export and the load in every clip's scene."""
    clips = pd.read_parquet(workdir / "results" / "clips" / "index.parquet").set_index("clip_id")
    row = clips.loc["ErgoSynth_S02__S02-twist-lift-02__f00000"]
    assert row["split"] == "val" and row["flavour"] == "smplx"
    subject = tmp_path / "worker.yaml"
    subject.write_text("subject_id: worker 7\nstature_m: 1.76\nmass_kg: 84\nsex: female\nrom_trunk_flexion_deg: 60\n")
    out = tmp_path / "out"
    motion = Path(row["amass_path"])
    assert _run(workdir, motion if motion.is_absolute() else workdir / motion, "--subject", subject,
                "--payload-kg", "10", "--start-s", "0.5", "--duration-s", "4", "--no-gif", "--out", out) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["subject"]["subject_id"] == "worker-7" and report["subject"]["rom_trunk_flexion_deg"] == 60.0
    assert report["subject"]["stature_m"] == 1.76 and report["payload_kg"] == [10.0]
    (age,) = [w for w in report["warnings"] if w["name"] == "subject_age_default"]  # worker.yaml has no age_years
    assert age["details"]["file"] == str(subject) and report["subject"]["age_years"] == 40.0
    assert "subject_age_default" in (out / "advice.md").read_text()
    assert report["span_s"] == pytest.approx([0.5, 4.5])
    assert report["category"] in ("stoop_bend", "crouch", "reach", "overhead", "turning_locomotion")
    assert not (out / "comparison.gif").exists()
    with np.load(out / "corrected_smpl.npz") as npz:
        assert npz["poses"].shape[1] == 165 and str(npz["surface_model_type"]) == "smplx"
        assert float(npz["mocap_frame_rate"]) == 30.0 and npz["pose_hand"].shape[1] == 90


@pytest.mark.slow
@pytest.mark.parametrize("args, message", [
    (["--subject-id", "nobody", "--task", "crouch"], "--subject-id 'nobody' is not in"),
    (["--subject-id", SUBJECT, "--task", "juggling"], "--task 'juggling': the policy was not trained for"),
    (["--subject-id", SUBJECT, "--task", "crouch", "--duration-s", "1.0"], "shorter than the"),
    (["--subject-id", SUBJECT, "--task", "crouch", "--start-s", "99"], "--start-s 99 is outside the recording"),
    (["--subject-id", SUBJECT, "--task", "crouch", "--policy", "results/rl/nothing"], "no such policy"),
    (["--task", "crouch"], "no subject"),
])
def test_bad_inputs_exit_2_and_leave_no_output(workdir, val_motion, tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert _run(workdir, val_motion, *args, "--out", out) == 2
    err = capsys.readouterr().err
    assert err.startswith("ergorl: error: ") and message in err, err
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


@pytest.mark.slow
def test_bad_files_are_named(workdir, tmp_path, capsys):
    broken = tmp_path / "broken_poses.npz"
    broken.write_bytes(b"not a zip")
    assert _run(workdir, broken, "--subject-id", SUBJECT, "--out", tmp_path / "a") == 2
    assert f"{broken}: not an .npz archive" in capsys.readouterr().err
    subject = tmp_path / "worker.yaml"
    subject.write_text("stature_m: 1.78\nmass_kg: 80\nsex: male\nshoe_size: 44\n")
    assert _run(workdir, broken, "--subject", subject, "--out", tmp_path / "b") == 2
    err = capsys.readouterr().err
    assert "unknown subject fields ['shoe_size']" in err and str(subject) in err
    existing = tmp_path / "exists"
    existing.mkdir()
    assert _run(workdir, broken, "--subject-id", SUBJECT, "--out", existing) == 2
    assert "already exists" in capsys.readouterr().err


def test_subject_fields_are_checked(tmp_path):
    fields = validate_subject_fields({"stature_m": "1.7", "mass_kg": 70, "gender": "Female",
                                      "rom_trunk_flexion_deg": 60}, "worker.yaml")
    assert fields == {"sex": "female", "stature_m": 1.7, "mass_kg": 70.0, "rom_trunk_flexion_deg": 60.0}
    with pytest.raises(DataFormatError, match="missing subject fields \\['mass_kg'\\]"):
        validate_subject_fields({"stature_m": 1.7, "sex": "male"}, "worker.yaml")
    with pytest.raises(DataFormatError, match="stature_m = 178 is outside"):
        validate_subject_fields({"stature_m": 178, "mass_kg": 70, "sex": "male"}, "worker.yaml")
    with pytest.raises(DataFormatError, match="sex 'x' is unknown"):
        validate_subject_fields({"stature_m": 1.7, "mass_kg": 70, "sex": "x"}, "worker.yaml")


def test_recordings_split_into_clips_without_losing_frames():
    assert split_clips(240, 240, 64) == [(0, 240)]
    assert split_clips(500, 240, 64) == [(0, 240), (240, 500)]  # a 20-frame remainder joins the last clip
    assert split_clips(560, 240, 64) == [(0, 240), (240, 480), (480, 560)]
    with pytest.raises(ValueError):
        split_clips(50, 240, 64)


def test_advice_names_the_corrected_motions_and_their_spans():
    n = 240
    residual = np.zeros((n, len(JOINT_NAMES)))
    knees = [JOINT_NAMES.index("right_knee"), JOINT_NAMES.index("left_knee")]
    trunk = JOINT_NAMES.index("abdomen_y")
    residual[60:100, knees] = np.radians(10.0)  # 2.0-3.3 s: knees bent 10 deg more
    residual[60:100, trunk] = -np.radians(8.0)  # and the trunk 8 deg more upright
    l5s1 = np.full(n, 2500.0)
    original = l5s1.copy()
    original[70] = 4100.0
    l5s1[70] = 2900.0
    features = np.zeros((n, N_FEATURES))
    steps = ClipSteps(0.0, residual, np.zeros((n, len(JOINT_NAMES))), l5s1, original, features, features)
    (line,) = advice_lines([steps], "stoop_bend")
    assert "bend the knees about 10 deg more" in line and "keep the trunk about 8 deg more upright" in line
    assert line.startswith("**2.0-3.3 s**") and "while bending and lifting" in line
    assert "peak L5/S1 falls from 4.1 to 2.9 kN" in line
    assert advice_lines([steps], "crouch", threshold_deg=12.0) == []
    assert signal_spans(np.r_[np.zeros(5), np.full(3, 5.0), np.zeros(5)], 2.0, 5, 1) == []  # too short


# ============================================================ continuity, naming, refusals, batches


def _write_cut(source: Path, target: Path, mode: str) -> Path:
    """An AMASS file of ``source``'s format: its first ``mode`` seconds, or (``mode="mirror"``) the
    motion followed by itself played backwards (a continuous recording twice as long)."""
    with np.load(source, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    n = len(arrays["poses"])
    fps = float(arrays.get("mocap_framerate", arrays.get("mocap_frame_rate")))
    for key, value in arrays.items():
        if value.ndim >= 1 and len(value) == n and key not in ("betas",):
            arrays[key] = np.concatenate([value, value[::-1]]) if mode == "mirror" else value[: int(float(mode) * fps)]
    if "mocap_time_length" in arrays:
        arrays["mocap_time_length"] = np.array(len(arrays["poses"]) / fps)
    target.parent.mkdir(parents=True, exist_ok=True)
    np.savez(target, **arrays)
    return target


@pytest.fixture(scope="module")
def long_runs(workdir, new_worker_motion, tmp_path_factory) -> dict[str, Path]:
    """A 10.2 s recording (two clips) outside the workflow's data, of a worker no model has seen,
    corrected under two names, and once with a load heavy enough to stop the body in the first clip."""
    root = tmp_path_factory.mktemp("long")
    first = _write_cut(new_worker_motion, root / "a" / "shift_poses.npz", "mirror")
    renamed = root / "b" / "renamed copy_poses.npz"
    renamed.parent.mkdir()
    renamed.write_bytes(first.read_bytes())
    outs = {}
    for key, motion, extra in (("first", first, []), ("renamed", renamed, []), ("heavy", first, ["--payload-kg", "40"])):
        outs[key] = root / f"out_{key}"
        assert _run(workdir, motion, "--subject-id", NEW_WORKER, "--duration-s", "10.2", "--no-gif", *extra,
                    "--out", outs[key]) == 0
    return outs


@pytest.mark.slow
def test_clips_chain_into_one_continuous_motion(long_runs):
    out = long_runs["first"]
    report = json.loads((out / "report.json").read_text())
    first, second = report["clips"]
    assert (first["frames"], second["frames"]) == (240, 66)
    cont = report["continuity"]
    assert cont["frames"] == 306 and cont["covers_s"] == pytest.approx([0.0, 10.2]) and cont["fps"] == 30.0
    assert first["corrected_start"] == first["original_start"] == "recording"
    for side in ("original", "corrected"):  # each run's second clip starts where its first ended
        assert first["termination"][side] is None and second[f"{side}_start"] == "chained"
        assert 0.0 < second["chain_gap_cm"][side] < 15.0  # the body's drift from the recording, not a jump
    assert cont["valid_frames"] == 306 and cont["restart_frames"] == [] and cont["chained_clips"] == [second["clip_id"]]
    arrays = np.load(out / "corrected.npz")
    assert arrays["frame_valid"].all() and len(arrays["frame_qpos"]) == 306
    assert list(arrays["clip_corrected_start"]) == ["recording", "chained"]
    with np.load(out / "corrected_smpl.npz") as npz:
        assert npz["poses"].shape[0] == 306 and npz["valid"].all() and float(npz["mocap_framerate"]) == 30.0
        # continuous at the clip boundary: the hips move no more from frame 239 to 240 than between other frames
        step = np.linalg.norm(np.diff(npz["trans"], axis=0), axis=1)
        assert step[239] < 5 * np.median(step) + 0.01


@pytest.mark.slow
def test_a_stopped_clip_is_masked_and_the_next_restarts_from_the_recording(long_runs):
    from ergorl.data.amass import load_amass

    out = long_runs["heavy"]
    report = json.loads((out / "report.json").read_text())
    first, second = report["clips"]
    reason = first["termination"]["corrected"]
    assert reason is not None and second["corrected_start"] == "recording"
    cont = report["continuity"]
    stop = first["valid_frames"]
    assert 0 < stop < 240 and cont["valid_frames"] == stop + 66 and cont["frames"] == 306
    assert cont["invalid_spans"] == [{"clip_id": first["clip_id"], "from_s": pytest.approx(stop / 30),
                                      "to_s": pytest.approx(8.0), "reason": reason}]
    assert cont["restart_frames"] == [stop, 240]
    assert report["outcome"]["runs"][0]["corrected"].startswith("stopped at ") and reason in report["outcome"]["runs"][0]["corrected"]
    with np.load(out / "corrected_smpl.npz") as npz:
        valid = npz["valid"]
        assert len(valid) == 306 and not valid[stop:240].any() and valid[:stop].all() and valid[240:].all()
        assert list(npz["restart_frames"]) == [stop, 240]
    # the masked frames are the recording's own pose
    motion = load_amass(out / "corrected_smpl.npz")
    assert motion.n_frames == 306 and np.isfinite(motion.pose_body).all()
    advice = (out / "advice.md").read_text()
    assert "marked invalid" in advice and "the simulated body starts again from the recording at 8.00 s" in advice


@pytest.mark.slow
def test_renaming_a_recording_changes_nothing(long_runs):
    a, b = long_runs["first"], long_runs["renamed"]
    for name in ("corrected.npz", "corrected_smpl.npz"):
        with np.load(a / name) as x, np.load(b / name) as y:
            assert x.files == y.files
            for key in x.files:
                np.testing.assert_array_equal(x[key], y[key], err_msg=f"{name}:{key}")
    ra, rb = (json.loads((d / "report.json").read_text()) for d in (a, b))
    assert ra.pop("motion") != rb.pop("motion")
    assert ra == rb
    assert all(c["clip_id"].startswith("rec-") for c in ra["clips"])  # content-derived, not the file name


@pytest.mark.slow
def test_a_2_s_recording_is_refused_by_name(workdir, val_motion, tmp_path, capsys):
    short = _write_cut(val_motion, tmp_path / "short_poses.npz", "2")
    out = tmp_path / "out"
    assert _run(workdir, short, "--subject-id", SUBJECT, "--out", out) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ergorl: error: {short}: the motion to correct lasts 2.00 s") and "shorter than the" in err
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


@pytest.mark.slow
def test_report_states_the_measured_outcome_and_the_warnings(corrected):
    report = json.loads((corrected / "report.json").read_text())
    outcome = report["outcome"]
    assert outcome["risk"] in ("lower", "unchanged", "higher") and len(outcome["teacher_seeds"]) == 4
    mean = outcome["mean_risk"]
    assert mean["change"] == pytest.approx(report["change"]["mean_risk"], abs=1e-9)
    assert (abs(mean["change"]) <= mean["threshold"]) == (outcome["risk"] == "unchanged")
    assert {t["term"] for t in outcome["risk_terms"]} == {"posture", "lumbar", "joint_load", "exact_reba", "compression"}
    assert "seed noise" in outcome["how_measured"] and outcome["runs"][0]["original"]
    names = [w["name"] for w in report["warnings"]]
    assert "phase_token_absent" in names and "task_inferred" not in names  # --task crouch was given
    assert report["task"]["source"] == "--task" and report["task"]["evidence"]["feet_alternations"] >= 0
    assert report["policy"]["selection_split"] is None  # the smoke run evaluates val only: the first seed
    assert "validation split is not used" in report["policy"]["chosen"]


@pytest.mark.slow
def test_batch_mode_writes_a_summary_and_survives_a_corrupt_file(workdir, val_motion, tmp_path, capsys):
    clips = pd.read_parquet(workdir / "results" / "clips" / "index.parquet").set_index("clip_id")
    other = Path(clips.loc["ErgoSynth_S02__S02-stoop-pick-01__f00000", "amass_path"])  # SMPL+H
    folder = tmp_path / "shift"
    _write_cut(val_motion, folder / "morning_poses.npz", "4")
    _write_cut(other if other.is_absolute() else workdir / other, folder / "noon_poses.npz", "4")
    (folder / "corrupt_poses.npz").write_bytes(b"not a zip")
    workers = tmp_path / "workers.tsv"
    workers.write_text("recording\tstature_m\tmass_kg\tsex\tsubject_id\nmorning_poses.npz\t1.80\t75\tmale\tanna\n"
                       "noon_poses.npz\t1.65\t60\tfemale\tben\ncorrupt_poses.npz\t1.7\t70\tfemale\tcarl\n")
    out = tmp_path / "out"
    assert _run(workdir, folder, "--subjects", workers, "--payload-kg", "10", "--no-gif", "--jobs", "2",
                "--out", out) == 1
    err = capsys.readouterr().err
    assert "corrupt_poses.npz" in err and "not an .npz archive" in err
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["recording"]) == ["corrupt_poses.npz", "morning_poses.npz", "noon_poses.npz"]
    assert list(summary["status"]) == ["failed", "ok", "ok"] and list(summary["subject"].fillna("")) == ["", "anna", "ben"]
    ok = summary[summary["status"] == "ok"]
    assert ok["mean_risk_original"].between(1, 15).all() and ok["risk_verdict"].isin(["lower", "unchanged", "higher"]).all()
    assert ok["main_correction"].str.contains("deg").all() and (ok["peak_l5s1_n_original"] > 0).all()
    assert sorted(p.name for p in out.iterdir()) == ["morning", "noon", "summary.csv", "summary.md"]
    assert ok["warnings"].str.contains("subject_age_default").all()  # workers.tsv has no age_years column
    for name in ("morning", "noon"):
        report = json.loads((out / name / "report.json").read_text())
        assert report["payload_kg"] == [10.0] and report["span_s"] == pytest.approx([0.0, 4.0])
        (age,) = [w for w in report["warnings"] if w["name"] == "subject_age_default"]
        assert age["details"]["file"] == f"{workers} (the row of {name}_poses.npz)" and str(workers) in age["message"]
    assert "| corrupt_poses.npz | failed: DataFormatError" in (out / "summary.md").read_text()


@pytest.mark.slow
def test_walks_are_recognised_in_the_smoke_recordings(workdir):
    """Every embedded walk is inferred as locomotion and nothing else is, from the clips' SMPL joints."""
    from ergorl.correct.inputs import infer_task

    trained = ("stoop_bend", "crouch", "reach", "overhead", "turning_locomotion")
    clips = pd.read_parquet(workdir / "results" / "clips" / "index.parquet")
    inferred = {r.clip_id: infer_task(np.load(workdir / r.path if not Path(r.path).is_absolute() else r.path)["joints"],
                                      trained) for r in clips.itertuples()}
    for r in clips.itertuples():
        assert (inferred[r.clip_id].category == "turning_locomotion") == (r.category == "turning_locomotion"), r.clip_id
    agree = np.mean([inferred[r.clip_id].category == r.category for r in clips.itertuples()])
    assert agree >= 0.9, agree


# ================================================================================ unit tests


def test_transfer_state_keeps_the_body_where_it_is_in_the_world():
    from scipy.spatial.transform import Rotation

    from ergorl.correct.pipeline import transfer_state
    from ergorl.correct.smpl_export import ClipFrame

    a = ClipFrame(np.radians(30.0), np.array([1.0, 2.0, 0.0]), 0.05)
    b = ClipFrame(np.radians(-70.0), np.array([3.0, 1.5, 0.0]), -0.02)
    rng = np.random.default_rng(0)
    qpos, qvel = rng.normal(size=35), rng.normal(size=34)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    moved, moved_vel = transfer_state(qpos, qvel, a, b)
    np.testing.assert_allclose(b.points(moved[:3]), a.points(qpos[:3]), atol=1e-12)  # same place in the world

    def world(frame, q):
        return frame.rotation @ Rotation.from_quat([q[4], q[5], q[6], q[3]]).as_matrix()

    np.testing.assert_allclose(world(b, moved), world(a, qpos), atol=1e-12)  # same orientation
    np.testing.assert_allclose(b.vectors(moved_vel[:3]), a.vectors(qvel[:3]), atol=1e-12)
    np.testing.assert_array_equal(moved[7:], qpos[7:])
    np.testing.assert_array_equal(moved_vel[3:], qvel[3:])
    back, back_vel = transfer_state(moved, moved_vel, b, a)
    np.testing.assert_allclose(back[:3], qpos[:3], atol=1e-12)
    np.testing.assert_allclose(back_vel, qvel, atol=1e-12)


@pytest.mark.slow
def test_a_chained_state_lands_on_the_next_clips_first_frame(workdir, tmp_path):
    """A walk that turns between the clip starts (their retargeting frames differ in heading): the recording's state at the end of clip 1,
    moved into clip 2's retargeting frame, is clip 2's first frame (one frame of motion away), where
    the untransformed state is metres off."""
    from ergorl.correct.configs import workflow_config
    from ergorl.correct.inputs import known_subject, load_recording
    from ergorl.correct.pipeline import WorkflowFiles, _retarget, transfer_state
    from ergorl.correct.smpl_export import ClipFrame
    from ergorl.sim.humanoid import body_options, write_humanoid_xml

    clips = pd.read_parquet(workdir / "results" / "clips" / "index.parquet").set_index("clip_id")
    walk = Path(clips.loc[f"{NEW_WORKER}__S01-walk-turn-07__f00000", "amass_path"])
    motion = _write_cut(walk if walk.is_absolute() else workdir / walk, tmp_path / "walk_poses.npz", "mirror")
    config = workflow_config(workdir, ["config/smoke.yaml"])
    files = WorkflowFiles.of(config, workdir)
    smpl_dir = files.smpl_dir if files.smpl_dir.is_absolute() else workdir / files.smpl_dir
    recording = load_recording(motion, smpl_dir, 240, 64, None, 10.2)
    subject = known_subject(workdir / files.subjects, NEW_WORKER)  # the walk's own worker
    humanoids = tmp_path / "humanoids"
    write_humanoid_xml(subject, humanoids / f"{NEW_WORKER}.xml", **body_options(config["humanoid"]))
    index = _retarget(recording, "turning_locomotion", subject, 0.0, humanoids, tmp_path).set_index("clip_id")
    a, b = recording.clips
    ra, rb = (np.load(index.loc[c.clip_id, "path"]) for c in (a, b))
    fa, fb = (ClipFrame.of(c.joints, index.loc[c.clip_id, "heading_deg"], index.loc[c.clip_id, "floor_shift_m"])
              for c in (a, b))
    qpos, _ = transfer_state(ra["qpos"][-1], ra["qvel"][-1], fa, fb)
    one_frame = np.linalg.norm(rb["qpos"][1, :3] - rb["qpos"][0, :3])
    assert np.linalg.norm(qpos[:3] - rb["qpos"][0, :3]) < 2 * one_frame + 0.005
    assert abs(np.dot(qpos[3:7], rb["qpos"][0, 3:7])) > 0.999  # the same orientation
    assert np.linalg.norm(ra["qpos"][-1, :3] - rb["qpos"][0, :3]) > 1.0


def _joints(n: int, walk: bool, travel_m: float) -> np.ndarray:
    """Synthetic SMPL joints (n, 24, 3) at 30 Hz: upright, the hips moving ``travel_m`` along x,
    the feet alternating 0.3 m apart (``walk``) or side by side."""
    from ergorl.smpl.skeleton import JOINT_INDEX as J

    t = np.arange(n) / 30.0
    x = travel_m * t / t[-1]
    joints = np.zeros((n, 24, 3))
    joints[:, :, 0] = x[:, None]
    height = {"pelvis": 0.95, "left_hip": 0.9, "right_hip": 0.9, "neck": 1.5, "head": 1.65, "left_wrist": 0.9,
              "right_wrist": 0.9, "left_ankle": 0.08, "right_ankle": 0.08}
    for name, z in height.items():
        joints[:, J[name], 2] = z
    joints[:, J["left_hip"], 1], joints[:, J["right_hip"], 1] = 0.1, -0.1
    if walk:
        swing = 0.15 * np.sin(2 * np.pi * 0.9 * t)
        joints[:, J["left_ankle"], 0] += swing
        joints[:, J["right_ankle"], 0] -= swing
    return joints


def test_task_inference_sees_walking():
    from ergorl.correct.inputs import infer_task
    from ergorl.errors import ConfigError

    trained = ("stoop_bend", "crouch", "reach", "overhead", "turning_locomotion")
    walk = infer_task(_joints(150, walk=True, travel_m=4.0), trained)
    assert walk.category == "turning_locomotion" and walk.inferred and walk.evidence["feet_alternations"] >= 4
    assert "a walk" in walk.reason
    slide = infer_task(_joints(150, walk=False, travel_m=4.0), trained)  # travel without steps is no walk
    assert slide.category == "reach" and slide.evidence["feet_alternations"] == 0
    stand = infer_task(_joints(150, walk=True, travel_m=0.0), trained)  # stepping on the spot: no travel
    assert stand.category != "turning_locomotion"
    with pytest.raises(ConfigError, match="the motion is a walk .* no trained policy handles locomotion"):
        infer_task(_joints(150, walk=True, travel_m=4.0), ("stoop_bend", "reach"))
    given = infer_task(_joints(150, walk=True, travel_m=4.0), ("stoop_bend", "reach"), given="reach")
    assert given.category == "reach" and given.source == "--task" and not given.inferred


def test_clip_ids_derive_from_the_content_and_the_span():
    from ergorl.correct.inputs import content_digest
    from ergorl.smpl.motion import BodyMotion

    rng = np.random.default_rng(1)
    motion = BodyMotion(rng.normal(size=(90, 3)), rng.normal(size=(90, 63)), rng.normal(size=(90, 3)),
                        np.zeros(16), "male", 30.0, Path("a_poses.npz"), "smplh")
    renamed = BodyMotion(motion.root_orient, motion.pose_body, motion.trans, motion.betas, "male", 30.0,
                         Path("elsewhere/b_poses.npz"), "smplh")
    assert content_digest(motion, 0, 90) == content_digest(renamed, 0, 90)
    assert content_digest(motion, 0, 90) != content_digest(motion, 10, 100)
    changed = BodyMotion(motion.root_orient, motion.pose_body + 1e-6, motion.trans, motion.betas, "male", 30.0,
                         Path("a_poses.npz"), "smplh")
    assert content_digest(changed, 0, 90) != content_digest(motion, 0, 90)


def test_the_default_seed_is_chosen_on_the_training_split_never_validation(tmp_path):
    from ergorl.correct.policy import choose_policy

    rl, ev = tmp_path / "rl", tmp_path / "eval"
    for seed in (0, 1, 2):
        (rl / "proposed" / f"seed_{seed}").mkdir(parents=True)
        (rl / "proposed" / f"seed_{seed}" / "model.zip").write_bytes(b"")

    def summary(seed: int, split: str, success: float) -> None:
        path = ev / "proposed" / f"seed_{seed}" / split / "summary.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"metrics": {"success": success}}))

    for seed, success in ((0, 0.2), (1, 0.9), (2, 0.5)):
        summary(seed, "val", success)  # seed 1 is best on validation: never used
    choice = choose_policy(None, rl, ev, {"proposed": {}})
    assert choice.seed == 0 and choice.selection_split is None and "validation split is not used" in choice.reason
    for seed, success in ((0, 0.3), (1, 0.1), (2, 0.6)):
        summary(seed, "train", success)
    choice = choose_policy(None, rl, ev, {"proposed": {}})
    assert choice.seed == 2 and choice.selection_split == "train" and "train split" in choice.reason
    given = choose_policy(rl / "proposed" / "seed_1", rl, ev, {"proposed": {}})
    assert given.seed == 1 and given.reason == "given" and given.selection_split is None


def test_verdict_compares_the_change_with_the_teachers_seed_noise():
    from ergorl.correct.outcome import verdict

    noisy = verdict("mean_risk", [8.0, 8.2, 7.8, 8.1], [7.9, 8.1, 7.7, 8.0])  # -0.1 within 2 x ~0.17
    assert noisy.verdict == "unchanged" and noisy.change == pytest.approx(-0.1)
    assert noisy.seed_noise == pytest.approx(np.std([8.0, 8.2, 7.8, 8.1], ddof=1))
    assert verdict("mean_risk", [8.0, 8.01, 7.99, 8.0], [7.5, 7.51, 7.49, 7.5]).verdict == "lower"
    assert verdict("mean_risk", [8.0, 8.01, 7.99, 8.0], [8.5, 8.51, 8.49, 8.5]).verdict == "higher"
    with pytest.raises(ValueError):
        verdict("mean_risk", [8.0], [7.0])


def test_risk_terms_say_which_moved():
    from ergorl.correct.outcome import TermSteps, risk_terms, terms_sentence
    from ergorl.risk.features import FEATURE_NAMES

    n = 40
    column = {name: FEATURE_NAMES.index(name) for name in ("reba_graded_last", "lumbar_term_last", "strength_term_last")}
    fo, fk = np.zeros((n, N_FEATURES)), np.zeros((n, N_FEATURES))
    fo[:, column["reba_graded_last"]], fk[:, column["reba_graded_last"]] = 6.0, 5.0
    fo[:, column["lumbar_term_last"]], fk[:, column["lumbar_term_last"]] = 1.0, 0.95
    fo[:, column["strength_term_last"]], fk[:, column["strength_term_last"]] = 1.0, 1.5
    original = TermSteps(fo, np.full(n, 3000.0), np.full((n, 28), 20.0))
    corrected = TermSteps(fk[:30], np.full(30, 2980.0), np.full((30, 28), 25.0))  # stopped after 30 steps
    terms = {t.term: t for t in risk_terms([(original, corrected)])}
    assert terms["posture"].moved and terms["posture"].change == pytest.approx(-1.0)
    assert not terms["lumbar"].moved and terms["lumbar"].change == pytest.approx(-0.05)
    assert terms["joint_load"].moved and terms["joint_load"].change == pytest.approx(0.5)
    assert not terms["compression"].moved and terms["compression"].change == pytest.approx(-20.0)
    sentence = terms_sentence(list(terms.values()))
    assert "posture fell 1.00 points" in sentence and "lumbar unchanged" in sentence and "joint load rose 0.50 points" in sentence


def test_named_warnings_for_subjects_payloads_and_failing_categories(tmp_path, caplog):
    from types import SimpleNamespace

    from ergorl.correct.checks import category_warnings, payload_warnings, subject_warnings

    subjects = pd.DataFrame({"subject_id": ["a", "b", "c"], "stature_m": [1.6, 1.7, 2.0], "mass_kg": [60.0, 70.0, 120.0]})
    subjects.to_parquet(tmp_path / "subjects.parquet")
    index = pd.DataFrame({"subject_id": ["a", "b", "c"], "split": ["train", "train", "val"],
                          "demo_load_kg": [5.0, 10.0, 30.0]})
    index.to_parquet(tmp_path / "index.parquet")
    with caplog.at_level("WARNING"):
        found = subject_warnings({"stature_m": 1.9, "mass_kg": 65.0}, tmp_path / "subjects.parquet",
                                 tmp_path / "index.parquet", "train")  # c (2.0 m) is not a training subject
    assert [w.name for w in found] == ["subject_outside_training_range"] and found[0].details["field"] == "stature_m"
    assert "[subject_outside_training_range]" in caplog.text
    demo = SimpleNamespace(payload_mode="demo", payload_jitter=(0.8, 1.2), payload_kg=(8.0, 20.0))
    assert payload_warnings(11.0, demo, tmp_path / "index.parquet", "train") == []  # 4..12 kg
    (high,) = payload_warnings(25.0, demo, tmp_path / "index.parquet", "train")
    assert high.name == "payload_outside_training_range" and high.details["high"] == pytest.approx(12.0)
    ranged = SimpleNamespace(payload_mode="range", payload_jitter=(1, 1), payload_kg=(8.0, 20.0))
    assert payload_warnings(0.0, ranged, None, "train")[0].details["low"] == 8.0
    episodes = tmp_path / "eval" / "proposed" / "seed_0" / "val" / "episodes.parquet"
    episodes.parent.mkdir(parents=True)
    pd.DataFrame({"category": ["reach"] * 4 + ["crouch"] * 2, "success": [1, 0, 0, 0, 1, 1]}).to_parquet(episodes)
    (fails,), rates = category_warnings(tmp_path / "eval", "proposed", 0, "reach")
    assert fails.name == "category_fails_in_evaluation" and rates == {"val": {"success": 0.25, "episodes": 4}}
    assert category_warnings(tmp_path / "eval", "proposed", 0, "crouch")[0] == []
    assert category_warnings(tmp_path / "eval", "proposed", 0, "overhead") == ([], {})


def test_a_worker_file_without_age_gets_a_named_warning(tmp_path, caplog):
    from ergorl.correct.checks import WARNING_NAMES, age_warnings

    worker = tmp_path / "worker.yaml"
    with caplog.at_level("WARNING"):
        (warning,) = age_warnings({"sex": "male", "stature_m": 1.8, "mass_kg": 80.0}, worker)
    assert warning.name == "subject_age_default" and warning.name in WARNING_NAMES
    assert warning.message.startswith(f"{worker} has no age_years: the worker is taken to be 40 years old")
    assert "add age_years" in warning.message and str(worker) in caplog.text and "[subject_age_default]" in caplog.text
    assert warning.details == {"file": str(worker), "key": "age_years", "default_years": 40.0}
    assert age_warnings({"sex": "male", "stature_m": 1.8, "mass_kg": 80.0, "age_years": 52.0}, worker) == []
    assert age_warnings(None, None) == []  # --subject-id: a subject of the workflow's own table


def test_workers_tables_are_checked(tmp_path):
    from ergorl.correct.batch import read_workers

    good = tmp_path / "workers.tsv"
    good.write_text("recording\tstature_m\tmass_kg\tsex\tsubject_id\na.npz\t1.8\t80\tmale\t\nb.npz\t\t\t\tErgoSynth_S01\n")
    workers = read_workers(good)
    assert workers["a.npz"].fields == {"sex": "male", "stature_m": 1.8, "mass_kg": 80.0}
    assert workers["b.npz"].fields is None and workers["b.npz"].subject_id == "ErgoSynth_S01"
    bad = tmp_path / "bad.tsv"
    bad.write_text("file\tstature_m\na.npz\t1.8\n")
    with pytest.raises(DataFormatError, match="no 'recording' column"):
        read_workers(bad)
    twice = tmp_path / "twice.tsv"
    twice.write_text("recording\tsubject_id\na.npz\tx\na.npz\ty\n")
    with pytest.raises(DataFormatError, match="recordings listed twice: a.npz"):
        read_workers(twice)
