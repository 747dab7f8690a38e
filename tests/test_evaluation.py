"""Evaluation stage: initialisations, teacher scoring, the metrics against hand-computed episodes, tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

from ergorl.errors import ConfigError
from ergorl.risk.features import FEATURE_INDEX, N_FEATURES
from ergorl.data.workers import NEW_WORKERS
from ergorl.evaluation.initialisations import (
    InitialisationSettings, draw_initialisations, episodes_of, reset_options, split_number, stratified_clips,
)
from ergorl.evaluation.job import teacher_seed
from ergorl.evaluation.metrics import (
    MetricSettings, across_seeds, episode_metrics, held_to_horizon, mean_squared_jerk, seed_summary, survived_jerk,
    with_smoothness,
)
from ergorl.evaluation.recorder import EpisodeRecord
from ergorl.evaluation.scoring import ScoringSettings, WindowScores, score_episodes, scored_steps
from ergorl.evaluation.tables import (
    CLAIMS, build_table, cell, method_statistics, new_worker_table, paper_comparison, table4_methods, verdict,
    write_new_worker_table, write_tables,
)
from ergorl.sim.tables import FREE_JOINT_NQ, KEY_SITES

CATEGORIES = ("stoop_bend", "crouch", "reach", "overhead", "turning_locomotion")


def _index(clips_per_category: int = 6) -> pd.DataFrame:
    rows = [{"clip_id": f"{c}-{k}-{split}", "category": c, "subject_id": f"S{k % 3}", "split": split}
            for split in ("train", "val") for c in CATEGORIES for k in range(clips_per_category)]
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------- initialisations

def test_initialisations_are_fixed_per_seed_and_differ_across_seeds():
    settings = InitialisationSettings(40, ("val", "train"), 1000)
    first = draw_initialisations(_index(), settings, [0, 1, 2], config_seed=0)
    again = draw_initialisations(_index(), settings, [0, 1, 2], config_seed=0)
    pd.testing.assert_frame_equal(first, again)
    assert len(first) == 40 * 3 * 2
    val0, val1 = episodes_of(first, "val", 0), episodes_of(first, "val", 1)
    assert list(val0.episode) == list(range(40))
    assert set(val0.clip_id) <= set(_index().query("split == 'val'").clip_id)
    assert not val0[["clip_id", "scene_index"]].equals(val1[["clip_id", "scene_index"]])
    assert val0.scene_index.between(0, 999).all() and (val0.start_frame == 0).all()
    assert val0.category.value_counts().to_dict() == {c: 8 for c in CATEGORIES}  # stratified: 40 / 5
    other = draw_initialisations(_index(), settings, [0], config_seed=1)
    assert not episodes_of(other, "val", 0)[["clip_id", "scene_index"]].equals(val0[["clip_id", "scene_index"]])
    options = reset_options(val0)
    assert options[0] == {"clip_id": val0.clip_id[0], "scene_index": int(val0.scene_index[0]), "start_frame": 0}


def test_stratified_clips_use_every_clip_before_repeating():
    clips = _index(3).query("split == 'val'")[["clip_id", "category"]]
    chosen = stratified_clips(clips, 15, np.random.default_rng(0))
    assert sorted(chosen.clip_id) == sorted(clips.clip_id)  # 15 = every clip once
    assert len(stratified_clips(clips, 20, np.random.default_rng(0))) == 20


def test_an_unknown_split_is_named():
    with pytest.raises(ConfigError, match="'test'"):
        draw_initialisations(_index(), InitialisationSettings(4, ("test",), 10), [0], 0)
    table = draw_initialisations(_index(), InitialisationSettings(4, ("val",), 10), [0], 0)
    with pytest.raises(ConfigError, match="seed 3"):
        episodes_of(table, "val", 3)


def test_new_workers_get_their_own_draws_and_leave_the_others_unchanged():
    index = pd.concat([_index(), pd.DataFrame([{"clip_id": f"new-{c}-{k}", "category": c, "subject_id": "N1",
                                                "split": NEW_WORKERS} for c in CATEGORIES for k in range(2)])])
    plain = draw_initialisations(index, InitialisationSettings(40, ("val", "train"), 1000), [0, 1], 0)
    settings = InitialisationSettings(40, ("val", "train"), 1000, new_workers=True)
    assert settings.all_splits == ("val", "train", NEW_WORKERS)
    table = draw_initialisations(index, settings, [0, 1], 0)
    pd.testing.assert_frame_equal(table[table.split != NEW_WORKERS].reset_index(drop=True), plain)  # Tables 1-3 as before
    new = episodes_of(table, NEW_WORKERS, 0)
    assert len(new) == 40 and set(new.subject_id) == {"N1"} and new.category.value_counts().to_dict() == {c: 8 for c in CATEGORIES}
    assert not new[["clip_id", "scene_index"]].equals(episodes_of(table, NEW_WORKERS, 1)[["clip_id", "scene_index"]])
    assert split_number(NEW_WORKERS, ("val",)) == split_number(NEW_WORKERS, ("val", "train", "test")) == 3
    assert [split_number(s, ("val", "train")) for s in ("val", "train")] == [0, 1]
    seeds = {teacher_seed(0, 0, split, ["val", "train"]) for split in ("val", "train", NEW_WORKERS)}
    assert len(seeds) == 3 and teacher_seed(0, 0, NEW_WORKERS, ["val"]) == teacher_seed(0, 0, NEW_WORKERS, ["val", "train"])
    with pytest.raises(ConfigError, match="evaluation.heldout_subjects"):
        draw_initialisations(_index(), settings, [0], 0)  # no clip of a new worker


# -------------------------------------------------------------------------------------------- scoring

@settings(max_examples=60, deadline=None)
@given(executed=st.integers(1, 300), stride=st.integers(1, 20))
def test_scored_steps_end_at_the_last_executed_step(executed, stride):
    steps = scored_steps(executed, stride)
    assert steps[-1] == executed - 1 and (np.diff(steps) > 0).all() and steps[0] >= 0
    assert (np.diff(steps)[:-1] == stride).all() if len(steps) > 2 else True
    assert len(steps) == executed // stride + (executed % stride != 0)


class _Teacher:
    """A stand-in teacher: mu = first feature, rho = second; records the samples asked for."""

    def __init__(self):
        self.calls = []

    def stats(self, x, n_samples, generator):
        self.calls.append((len(x), n_samples))
        return x[:, 0].copy(), x[:, 1].copy()


def _record(executed: int, planned: int, termination=None, mu=None, offset_m=0.05, goal_error=0.0,
            goal_frame=None, kind="target_region") -> EpisodeRecord:
    record = EpisodeRecord(0, "clip", "stoop_bend", "S0", 3, kind, 10.0, planned,
                           goal_frame if goal_frame is not None else planned // 2, 0, 0.1)
    n, keys = executed, len(KEY_SITES)
    reference = np.zeros((n, keys, 3))
    record.steps = {
        "targets": np.zeros((n, 28)), "residual": np.full((n, 28), 0.01), "qpos": np.zeros((n, FREE_JOINT_NQ + 28)),
        "qvel": np.zeros((n, 34)), "torque": np.full((n, 28), 2.0), "l5s1_n": np.linspace(1000, 2000, n),
        "key_positions": reference + np.array([offset_m, 0, 0]), "reference_key_positions": reference,
        "pelvis": np.zeros((n, 3)), "reference_pelvis": np.zeros((n, 3)),
        "mu_hat": np.full(n, 0.5), "rho_hat": np.zeros(n),
        "features": np.concatenate([np.stack([np.full(n, 0.5) if mu is None else mu, np.zeros(n)], axis=1),
                                    np.zeros((n, N_FEATURES - 2))], axis=1),
    }
    for name, value in (("reba_last", 7.0), ("reba_graded_last", 7.4), ("lumbar_term_last", 0.5),
                        ("strength_term_last", 1.25)):
        record.steps["features"][:, FEATURE_INDEX[name]] = value
    record.termination, record.goal_error_m, record.last_cursor = termination, goal_error, executed
    return record


def test_score_episodes_reads_every_stride_window_and_the_last():
    teacher = _Teacher()
    records = [_record(10, 10, mu=np.arange(10) / 10), _record(3, 10, termination="fall", mu=np.array([.1, .2, .3]))]
    records[1].steps["features"][1, 0] = np.nan  # a diverged window, not the scored one
    scores = score_episodes(teacher, records, ScoringSettings(samples=64, stride=4), seed=0)
    assert list(scores[0].step) == [3, 7, 9] and np.allclose(scores[0].mu, [0.3, 0.7, 0.9])
    assert list(scores[1].step) == [2] and np.allclose(scores[1].mu, [0.3])
    assert teacher.calls == [(4, 64)]
    records[1].steps["features"][2, 0] = np.nan
    worst = score_episodes(_Teacher(), records, ScoringSettings(64, 4), 0)[1]
    assert worst.mu[0] == 1.0 and worst.rho[0] == 1.0  # a non-finite window scores the worst


# -------------------------------------------------------------------------------------------- metrics

def _scores(steps, mu, rho):
    steps = np.asarray(steps)
    return WindowScores(steps, np.asarray(mu, float), np.asarray(rho, float), np.full(len(steps), 0.5),
                        np.zeros(len(steps)))


def test_a_successful_episode_by_hand():
    record = _record(8, 8)
    row = episode_metrics(record, _scores([3, 7], [0.5, 0.7], [0.0, 1.0]), MetricSettings(stride=4))
    assert row["mean_risk"] == pytest.approx(1 + 14 * 0.6) and row["tail_prob"] == pytest.approx(0.5)
    assert row["mean_risk"] == row["mean_risk_executed"]
    assert row["high_risk"] and row["max_rho"] == 1.0
    assert row["deviation"] == pytest.approx(0.5)  # 5 cm at a 10 cm scale, every step
    assert row["goal_term"] == 0.0 and row["task_error"] == pytest.approx(0.25)
    assert row["success"] and row["survived"] and row["termination"] == "none"
    assert row["residual_rad"] == pytest.approx(0.01) and row["effort"] == pytest.approx(28 * 4.0)
    assert row["student_mean_risk"] == pytest.approx(1 + 14 * 0.5)
    assert row["student_teacher_gap"] == pytest.approx(14 * 0.1)  # |0.5 - 0.5| and |0.5 - 0.7|, mean 0.1
    assert (row["exact_reba"], row["graded_reba"], row["lumbar_term"], row["strength_term"]) == (7.0, 7.4, 0.5, 1.25)
    assert row["peak_l5s1_n"] == pytest.approx(2000.0)
    assert row["peak_l5s1_n"] == pytest.approx(2000)


def test_a_terminated_episode_holds_its_last_window_to_the_horizon():
    record = _record(6, 10, termination="fall", goal_frame=8)
    row = episode_metrics(record, _scores([1, 3, 5], [0.2, 0.4, 0.6], [0.0, 0.2, 0.4]), MetricSettings(stride=2))
    # held windows: 0.2 0.4 0.6 | 0.6 0.6 (slots at steps 7 and 9 of the 10-step horizon)
    assert row["mean_risk"] == pytest.approx(1 + 14 * 0.48)
    assert row["mean_risk_executed"] == pytest.approx(1 + 14 * 0.4)
    assert row["tail_prob"] == pytest.approx((0 + .2 + .4 + .4 + .4) / 5)
    assert not row["high_risk"]  # max rho 0.4 < 0.5
    assert row["deviation"] == pytest.approx((6 * 0.5 + 4) / 10)  # the 4 steps it missed count as failed
    assert row["goal_term"] == 1.0  # ended before the goal frame
    assert not row["success"] and not row["survived"] and row["termination"] == "fall"


def test_the_objective_decides_success_of_a_surviving_episode():
    missed = episode_metrics(_record(8, 8, goal_error=0.06), _scores([3, 7], [.5, .5], [0, 0]), MetricSettings(stride=4))
    assert missed["survived"] and not missed["success"] and missed["goal_term"] == pytest.approx(0.6)
    walk = episode_metrics(_record(8, 8, goal_error=0.4, kind="corridor_corner"), _scores([3, 7], [.5, .5], [0, 0]),
                           MetricSettings(stride=4))
    assert walk["success"] and walk["goal_term"] == pytest.approx(0.8)  # path tolerance 0.5 m, scale 0.5 m


def test_held_to_horizon_is_the_identity_for_a_full_episode():
    values = np.array([0.1, 0.2, 0.3])
    assert np.array_equal(held_to_horizon(values, 12, 12, 4), values)
    assert np.array_equal(held_to_horizon(values[:1], 2, 12, 4), [0.1, 0.1, 0.1])


def test_jerk_of_a_cubic():
    dt = 1 / 30
    t = np.arange(20) * dt
    angles = np.stack([0.5 * t ** 3, -2.0 * t ** 3], axis=1)
    assert mean_squared_jerk(angles, dt) == pytest.approx(((6 * 0.5) ** 2 + (6 * 2.0) ** 2) / 2, rel=1e-6)
    assert np.isnan(mean_squared_jerk(angles[:3], dt))


def test_seed_summary_and_smoothness():
    rows = pd.DataFrame([episode_metrics(_record(8, 8), _scores([3, 7], [.5, .7], [0, 1]), MetricSettings(stride=4)),
                         episode_metrics(_record(6, 10, "fall"), _scores([1, 3, 5], [.2, .4, .6], [0, .2, .4]),
                                         MetricSettings(stride=2))])
    rows["jerk"] = [2.0, 400.0]  # the terminated episode's fall transient
    summary = seed_summary(rows, np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    assert summary["success"] == 0.5 and summary["high_risk"] == 0.5 and summary["jerk"] == 2.0  # survived only
    assert summary["p95_risk"] == pytest.approx(4.8)
    assert with_smoothness(summary, 2.0)["smoothness"] == 1.0
    assert with_smoothness(summary, 1.0)["smoothness"] == 2.0
    with pytest.raises(ValueError, match="jerk"):
        with_smoothness(summary, 0.0)
    stats = across_seeds([{"m": 1.0}, {"m": 3.0}], ["m"])
    assert stats["m"] == (2.0, pytest.approx(np.sqrt(2.0)))


# --------------------------------------------------------------------------------------------- tables

METRICS = ("mean_risk", "tail_prob", "p95_risk", "high_risk", "task_error", "success", "survived", "residual_rad",
           "effort", "mean_risk_executed", "tail_prob_executed", "student_mean_risk", "student_teacher_gap",
           "deviation", "goal_term", "jerk", "exact_reba", "graded_reba", "lumbar_term", "strength_term", "peak_l5s1_n")


def _summaries(values: dict[str, float], seeds=(0, 1, 2), spread=0.1) -> list[dict]:
    out = []
    for method, base in values.items():
        for seed in seeds:
            metrics = {k: base + spread * (seed - 1) for k in METRICS}
            metrics["jerk"] = 2.0 if method == "rto" else 2.2 + 0.1 * seed
            out.append({"method": method, "seed": seed, "split": "val", "metrics": metrics, "terminations": {}})
    return out


LABELS = {"rto": "RTO", "spo": "SPO", "ppo": "PPO", "proposed": "Proposed", "no_subject": "W/o Subject"}


def test_table1_has_the_papers_layout():
    stats = method_statistics(_summaries({"rto": 10.0, "spo": 9.0, "ppo": 8.0, "proposed": 6.0}), "val")
    table, numeric = build_table("table1", ["rto", "spo", "ppo", "proposed", "absent"], stats, LABELS)
    assert list(table.columns) == ["RTO", "SPO", "PPO", "Proposed"]
    assert list(table.index)[:6] == ["Mean risk", "Tail prob.", "Task error", "Success", "Res. mag.", "Smoothness"]
    assert table.loc["Smoothness", "RTO"] == "1.00"  # exactly, by definition
    assert table.loc["Mean risk", "SPO"] == "9.00 ± 0.10"
    assert table.loc["Smoothness", "Proposed"] == f"{2.3 / 2.0:.2f} ± 0.05"
    assert set(numeric.method) == {"rto", "spo", "ppo", "proposed"}
    t2, _ = build_table("table2", ["spo", "ppo", "proposed"], stats, LABELS)
    assert list(t2.index) == ["SPO", "PPO", "Proposed"] and list(t2.columns) == ["P95 risk", "High-risk episodes"]
    t3, _ = build_table("table3", ["no_subject", "proposed"], stats, LABELS)
    assert list(t3.index) == ["Proposed"] and list(t3.columns) == ["Mean risk", "Tail prob.", "Success"]


def test_every_split_gets_its_tables_and_only_val_the_paper_comparison(tmp_path):
    summaries = []
    for split, offset in (("val", 0.0), ("train", 1.0)):
        for summary in _summaries({"rto": 10.0 + offset, "spo": 9.0, "ppo": 8.0, "proposed": 6.0, "no_subject": 7.0}):
            summaries.append({**summary, "split": split})
    episodes = pd.DataFrame([{"method": s["method"], "seed": s["seed"], "split": s["split"], "category": "crouch",
                              "success": 1.0, "mean_risk": 5.0} for s in summaries])
    evaluation = {"splits": ["val", "train"], "labels": LABELS,
                  "tables": {"table1": ["rto", "spo", "ppo", "proposed"], "table2": ["spo", "ppo", "proposed"],
                             "table3": ["no_subject", "proposed"]}}
    written = {p.name for p in write_tables(summaries, episodes, evaluation, tmp_path)}
    for name in ("table1", "table2", "table3", "extra", "risk_terms"):
        assert {f"{name}.md", f"{name}_train.md", f"{name}.tex", f"{name}_train.csv"} <= written
    assert {"categories_train.md", "terminations_train.md", "paper_comparison.md"} <= written
    assert "paper_comparison_train.md" not in written
    assert "11.00 ± 0.10" in (tmp_path / "table1_train.md").read_text()  # the train split's own numbers
    assert "11.00" not in (tmp_path / "table1.md").read_text()
    assert (tmp_path / "table1_train.tex").read_text().startswith("\\begin{table}")


def test_mean_sd_cells():
    assert cell(6.153, 0.234, 2, seeds=5) == "6.15 ± 0.23"
    assert cell(6.153, 0.234, 2, seeds=1) == "6.15"
    assert cell(1.0, 0.0, 2, seeds=5, exact=True) == "1.00"


def test_orderings_clear_in_the_mean_or_not():
    clear = method_statistics(_summaries({"rto": 10.0, "spo": 9.0, "ppo": 8.0, "proposed": 6.0}), "val")
    claim = next(c for c in CLAIMS if c.metric == "mean_risk" and "rto" in c.chain)
    assert verdict(claim, clear)[0] == "clear"
    close = method_statistics(_summaries({"rto": 10.0, "spo": 9.95, "ppo": 9.9, "proposed": 9.85}), "val")
    assert verdict(claim, close)[0] == "in the mean"
    wrong = method_statistics(_summaries({"rto": 6.0, "spo": 9.0, "ppo": 8.0, "proposed": 10.0}), "val")
    assert verdict(claim, wrong)[0] == "no"
    assert verdict(claim, {"rto": clear["rto"]})[0].startswith("n/a")
    text = paper_comparison(clear, LABELS, {"table1": ["rto", "spo", "ppo", "proposed"], "table2": ["spo"],
                                            "table3": ["proposed"]})
    assert "| Proposed | Mean risk | 6.15 ± 0.23 | 6.00 ± 0.10 |" in text
    assert "| mean risk: Proposed < PPO < SPO < RTO | clear |" in text


def test_smoothness_needs_rto_of_the_same_seed():
    summaries = [s for s in _summaries({"rto": 1.0, "proposed": 1.0}) if not (s["method"] == "rto" and s["seed"] == 2)]
    with pytest.raises(ValueError, match="seed 2"):
        method_statistics(summaries, "val")


def test_fall_transients_do_not_enter_the_smoothness():
    """A policy that falls less must not look smoother for it: only survived episodes' jerk counts."""
    def seed(jerks, survived):
        rows = pd.DataFrame({"jerk": jerks, "survived": survived})
        return {"jerk": survived_jerk(rows)}

    rto = seed([1.0, 1.0, 900.0, 900.0], [True, True, False, False])  # two falls
    policy = seed([2.0, 2.0, 2.0, 900.0], [True, True, True, False])  # one fall, jerkier corrections
    assert rto["jerk"] == 1.0 and policy["jerk"] == 2.0
    assert with_smoothness(policy, rto["jerk"])["smoothness"] == 2.0  # rougher, whatever the falls
    none = seed([900.0], [False])
    assert np.isnan(none["jerk"]) and np.isnan(with_smoothness(policy, none["jerk"])["smoothness"])
    assert np.isnan(with_smoothness(none, 1.0)["smoothness"])


def test_the_gate_scripts_report_survival_not_success(monkeypatch):
    """scripts/evaluate_policies.py and scripts/probe_learning.py run rl.rollout's episodes, which
    know no task objective: they report ``survived``, never Table 1's ``success``."""
    from pathlib import Path
    from types import SimpleNamespace

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "scripts"))
    import evaluate_policies
    import probe_learning

    table = pd.DataFrame({"survived": [True, False, True, True], "category": ["reach", "reach", "crouch", "crouch"],
                          "mu_hat": 0.3, "rho_hat": 0.1, "residual": 0.01, "return": -5.0, "task": -0.2})
    gate = evaluate_policies.summarise(table, SimpleNamespace(total=0.0, count=0))
    probe = probe_learning.summary(table)
    for row in (gate, probe):
        assert row["survived"] == 0.75 and "success" not in row
    assert gate["by_category"] == {"crouch": 1.0, "reach": 0.5}


def test_table4_puts_the_new_workers_beside_the_seen_ones(tmp_path):
    seen = _summaries({"rto": 8.0, "proposed": 7.0, "ppo": 7.5})
    new = [{**s, "split": NEW_WORKERS, "metrics": {**s["metrics"], "mean_risk": s["metrics"]["mean_risk"] + 0.5 + 0.1 * s["seed"],
                                                    "success": s["metrics"]["success"] - 0.2}} for s in seen]
    new = [s for s in new if s["method"] != "ppo"]  # ppo has no new-worker evaluation: left out
    table, numeric = new_worker_table(seen + new, ["rto", "proposed", "ppo"], LABELS)
    assert list(table.columns) == ["RTO", "Proposed"]
    assert list(table.index) == [f"{m}: {w}" for m in ("Mean risk", "Tail prob.", "Success")
                                 for w in ("new workers", "seen workers", "gap (new − seen)")]
    # seen: 7.0 +- 0.1 (Table 1's cell); new: seen + 0.5 + 0.1 seed = 7.4, 7.6, 7.8; gap per seed 0.5, 0.6, 0.7
    assert table.loc["Mean risk: seen workers", "Proposed"] == "7.00 ± 0.10"
    assert table.loc["Mean risk: new workers", "Proposed"] == "7.60 ± 0.20"
    assert table.loc["Mean risk: gap (new − seen)", "Proposed"] == "+0.60 ± 0.10"
    assert table.loc["Success: gap (new − seen)", "RTO"] == "-0.20 ± 0.00"
    gap = numeric[(numeric.method == "proposed") & (numeric.metric == "mean_risk") & (numeric.workers == "gap")].iloc[0]
    assert gap["mean"] == pytest.approx(0.6) and gap["sd"] == pytest.approx(0.1) and gap["seeds"] == 3
    assert set(numeric.workers) == {"new", "seen", "gap"}
    evaluation = {"tables": {"table1": ["rto", "spo", "ppo", "proposed"]}, "labels": LABELS}
    assert table4_methods(evaluation, seen + new) == ["rto", "spo", "ppo", "proposed"]
    assert table4_methods({"tables": {"table1": ["rto"], "table4": ["proposed"]}}, seen) == ["proposed"]
    assert table4_methods({"tables": {"table1": ["rto", "ppo"]}}, seen + new) == ["rto", "ppo", "proposed"]
    paths = write_new_worker_table(seen + new, evaluation, tmp_path / "table4_new_workers")
    assert [p.name for p in paths] == ["table4_new_workers.csv", "table4_new_workers.md", "table4_new_workers.tex"]
    assert "| Mean risk: gap (new − seen)" in paths[1].read_text() and paths[2].read_text().startswith("\\begin{table}")
    with pytest.raises(ValueError, match="seeds"):
        new_worker_table(seen + new[:-1], ["proposed"], LABELS)  # seed 2 of proposed only on val
    with pytest.raises(ValueError, match="no method"):
        new_worker_table(seen, ["rto"], LABELS)
