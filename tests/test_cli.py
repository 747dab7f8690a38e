"""`ergorl data inspect`: readable summaries and clear errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import babel_entry, babel_label
from ergorl.cli import main


def test_inspect_smplh(write_amass, capsys):
    path = write_amass(flavour="smplh", n=240, fps=120.0, gender="female")
    assert main(["data", "inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "SMPL+H" in out and "frames       240" in out and "fps          120" in out
    assert "duration     2.00 s" in out and "gender       female" in out and "betas (16)" in out


def test_inspect_smplx(write_amass, capsys):
    path = write_amass(name="x_stageii.npz", flavour="smplx", n=60, fps=59.94)
    assert main(["data", "inspect", str(path)]) == 0
    assert "SMPL-X" in capsys.readouterr().out


def test_inspect_babel(write_babel, capsys):
    path = write_babel({
        "1": babel_entry(1, "a/a/b/c_poses.npz", 4.0, frame_labels=[babel_label(["bend"], "bend", 0, 2),
                                                                  babel_label(["bend", "lean"], "lean", 2, 4)]),
        "2": babel_entry(2, "a/a/b/d_poses.npz", 2.0),
    })
    assert main(["data", "inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "sequences    2 (1 with frame labels, 1 sequence labels only)" in out
    assert "     2  bend" in out and "     1  lean" in out and "     1  walk" in out


def test_inspect_errors_are_clear(tmp_path, capsys):
    bad = tmp_path / "x_poses.npz"
    bad.write_text("nope")
    assert main(["data", "inspect", str(bad)]) == 2
    assert f"ergorl: error: {bad}: not a readable .npz archive" in capsys.readouterr().err
    assert main(["data", "inspect", str(tmp_path / "missing.npz")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "a.txt").write_text("")
    assert main(["data", "inspect", str(tmp_path / "a.txt")]) == 2
    assert "unknown file type" in capsys.readouterr().err


def test_console_script_is_installed(write_amass):
    script = Path(sys.executable).parent / "ergorl"
    result = subprocess.run([str(script), "data", "inspect", str(write_amass())], capture_output=True, text=True)
    assert result.returncode == 0 and "AMASS file" in result.stdout
