"""Subject descriptors: stature and segments from the rest body, norms, overrides."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ergorl.smpl.model import SmplBodyModels
from ergorl.body.subjects import build_subject_table, default_descriptors, read_overrides
from ergorl.errors import DataFormatError


@pytest.fixture(scope="module")
def models(smpl_dir):
    return SmplBodyModels(smpl_dir)


def betas(**values):
    b = np.zeros(16)
    for k, v in values.items():
        b[int(k[1:])] = v
    return b


def test_taller_subject_has_longer_segments(models):
    tall, short = default_descriptors(betas(b0=2), "male", models), default_descriptors(betas(b0=-2), "male", models)
    assert tall["stature_m"] - short["stature_m"] > 0.15
    for key in ("thigh_m", "shank_m", "upper_arm_m", "trunk_m", "leg_length_m"):
        assert tall[key] > short[key], key
    assert 1.55 < default_descriptors(betas(), "neutral", models)["stature_m"] < 1.85


def test_girth_raises_mass_not_stature(models):
    base, heavy = default_descriptors(betas(), "male", models), default_descriptors(betas(b1=2.5), "male", models)
    assert heavy["mass_kg"] > base["mass_kg"] * 1.15
    assert abs(heavy["stature_m"] - base["stature_m"]) < 0.03
    assert base["bmi"] == pytest.approx(23.0, abs=0.5)


def test_norm_defaults_by_sex(models):
    male, female = default_descriptors(betas(), "male", models), default_descriptors(betas(), "female", models)
    assert female["rom_trunk_flexion_deg"] > male["rom_trunk_flexion_deg"]
    assert female["strength_index"] < male["strength_index"]
    assert male["rom_knee_flexion_deg"] == pytest.approx(135 * 0.97)


def test_mass_override_propagates_to_derived_values(models):
    row = default_descriptors(betas(), "male", models, {"mass_kg": 95.0})
    assert row["mass_kg"] == 95.0 and row["bmi"] == pytest.approx(95.0 / row["stature_m"] ** 2)
    assert row["strength_index"] == pytest.approx((95 / 75) ** (2 / 3))


def test_overrides_tsv_errors(tmp_path):
    path = tmp_path / "o.tsv"
    path.write_text("subject_id\tmass_kg\theight\nA\t70\t1.8\n")
    with pytest.raises(DataFormatError, match="unknown columns \\['height'\\]"):
        read_overrides(path)
    path.write_text("subject_id\tmass_kg\nA\theavy\n")
    with pytest.raises(DataFormatError, match="'mass_kg' has non-numeric"):
        read_overrides(path)
    path.write_text("subject_id\tgender\nA\trobot\n")
    with pytest.raises(DataFormatError, match="'gender' has values \\['robot'\\]"):
        read_overrides(path)
    path.write_text("name\tmass_kg\nA\t70\n")
    with pytest.raises(DataFormatError, match="no 'subject_id' column"):
        read_overrides(path)
    with pytest.raises(DataFormatError, match="overrides TSV not found"):
        read_overrides(tmp_path / "missing.tsv")


def test_subject_table_from_clip_index(tmp_path, models, smpl_dir):
    rows = []
    for i, (sid, b0, gender) in enumerate([("DS_a", 1.5, "male"), ("DS_b", -1.5, "female")]):
        path = tmp_path / f"c{i}.npz"
        np.savez(path, root_orient=np.zeros((2, 3)), pose_body=np.zeros((2, 63)), trans=np.zeros((2, 3)),
                 joints=np.zeros((2, 24, 3)), betas=betas(b0=b0), gender=np.array(gender), fps=np.array(30.0),
                 frame_actions=np.array(["a", "a"]), category=np.array("crouch"))
        rows.append({"subject_id": sid, "path": str(path)})
    overrides = tmp_path / "o.tsv"
    overrides.write_text("subject_id\tmass_kg\trom_trunk_flexion_deg\nDS_b\t58.5\t60\nDS_z\t80\t70\n")
    table = build_subject_table(pd.DataFrame(rows), smpl_dir, overrides)
    assert list(table.subject_id) == ["DS_a", "DS_b"]
    a, b = table.set_index("subject_id").loc["DS_a"], table.set_index("subject_id").loc["DS_b"]
    assert a.stature_m > b.stature_m and b.mass_kg == 58.5 and b.rom_trunk_flexion_deg == 60
    assert a.gender == "male" and len(a.betas) == 16
