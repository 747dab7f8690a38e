"""Config checks that run before any job: data paths and cross-key consistency."""

from __future__ import annotations

import copy

import pytest
import yaml

from ergorl.configcheck import check_config, consistency_problems, data_path_problems
from ergorl.errors import ConfigError

from test_workflow import REPO


@pytest.fixture
def config() -> dict:
    """The default config, with the payload drawn from the range as real (load-free) AMASS needs."""
    loaded = copy.deepcopy(yaml.safe_load((REPO / "config" / "config.yaml").read_text()))
    loaded["scenes"]["payload_mode"] = "range"
    return loaded


def test_the_shipped_configs_pass(config):
    check_config(config)  # embedded default: no paths to check


def test_an_empty_amass_folder_is_refused(config, tmp_path):
    (tmp_path / "babel").mkdir()
    for split in ("train", "val"):
        (tmp_path / "babel" / f"{split}.json").write_text("{}")
    config["data"].update(amass_root=str(tmp_path / "amass"), babel_dir=str(tmp_path / "babel"))
    (tmp_path / "amass").mkdir()
    (problem,) = data_path_problems(config)
    assert "data.amass_root" in problem and "no AMASS motion file" in problem
    (tmp_path / "amass" / "CMU" / "01").mkdir(parents=True)
    (tmp_path / "amass" / "CMU" / "01" / "shape.npz").write_bytes(b"")
    assert data_path_problems(config)  # shape files are not motions
    (tmp_path / "amass" / "CMU" / "01" / "01_01_poses.npz").write_bytes(b"")
    assert data_path_problems(config) == []


def test_missing_babel_files_smpl_and_overrides_are_named(config, tmp_path):
    (tmp_path / "amass").mkdir()
    (tmp_path / "amass" / "a_stageii.npz").write_bytes(b"")
    (tmp_path / "babel").mkdir()
    (tmp_path / "babel" / "train.json").write_text("{}")
    config["data"].update(amass_root=str(tmp_path / "amass"), babel_dir=str(tmp_path / "babel"))
    config["body_model"]["smpl_dir"] = str(tmp_path)  # a folder without SMPL_NEUTRAL.pkl
    config["subjects"]["overrides_tsv"] = str(tmp_path / "nope.tsv")
    problems = data_path_problems(config)
    assert len(problems) == 3
    assert any("val.json not found" in p and "data.splits" in p for p in problems)
    assert any(p.startswith("body_model.smpl_dir") and "SMPL_NEUTRAL.pkl" in p for p in problems)
    assert any(p.startswith("subjects.overrides_tsv") and "nope.tsv" in p for p in problems)
    with pytest.raises(ConfigError) as error:
        check_config(config)
    assert str(error.value).count("\n  - ") == 3  # every problem in one message


def test_demo_payloads_need_recorded_loads(config, tmp_path):
    (tmp_path / "a_poses.npz").write_bytes(b"")
    (tmp_path / "train.json").write_text("{}")
    (tmp_path / "val.json").write_text("{}")
    config["data"].update(amass_root=str(tmp_path), babel_dir=str(tmp_path))
    config["scenes"]["payload_mode"] = "demo"
    (problem,) = data_path_problems(config)
    assert "scenes.payload_mode: demo" in problem and "payload_mode: range" in problem
    (tmp_path / "loads.tsv").write_text("feat_p\tdemo_load_kg\n")
    config["data"]["demo_loads_tsv"] = str(tmp_path / "loads.tsv")
    assert data_path_problems(config) == []
    config["data"]["demo_loads_tsv"] = str(tmp_path / "none.tsv")
    assert "data.demo_loads_tsv" in data_path_problems(config)[0]


def test_half_given_data_paths(config, tmp_path):
    config["data"]["amass_root"] = str(tmp_path)
    assert any("data.babel_dir is null" in p for p in data_path_problems(config))


@pytest.mark.parametrize("key, value, needle", [
    (("scenes", "payload_kg"), [15.0, 5.0], "scenes.payload_kg: [15.0, 5.0] has low > high; write it as [5.0, 15.0]"),
    (("embedded", "duration_s"), [20.0, 14.0], "embedded.duration_s"),
    (("scenes", "payload_jitter"), [1.2, 0.8], "scenes.payload_jitter"),
    (("risk", "windows", "episode_steps"), 16, "risk.windows.episode_steps (16) < risk.window_frames (32)"),
    (("risk", "teacher", "ddim_steps"), 200, "ddim_steps (200) > risk.teacher.diffusion_steps (100)"),
    (("safety", "lumbar_action_limit_n"), 7000.0, "lumbar_action_limit_n (7000.0) > safety.lumbar_limit_n"),
    (("clips", "clip_frames"), 16, "clips.clip_frames (16) < risk.window_frames (32)"),
])
def test_cross_key_checks(config, key, value, needle):
    section = config
    for part in key[:-1]:
        section = section[part]
    section[key[-1]] = value
    (problem,) = consistency_problems(config)
    assert needle in problem


def test_held_out_workers_need_the_seen_workers_val_split(config):
    config["evaluation"]["splits"] = ["train"]
    config["evaluation"]["heldout_subjects"] = "auto"
    (problem,) = consistency_problems(config)
    assert "evaluation.heldout_subjects" in problem and "add val to evaluation.splits" in problem
    config["evaluation"]["heldout_subjects"] = []
    assert consistency_problems(config) == []
    config["evaluation"]["splits"] = ["val"]
    config["evaluation"]["heldout_subjects"] = ["ErgoSynth_S01"]
    assert consistency_problems(config) == []
