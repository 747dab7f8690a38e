"""Rule code inputs: the ergorl modules a workflow script imports, transitively."""

from __future__ import annotations

from pathlib import Path

from ergorl.codedeps import package_dependencies

from test_workflow import REPO

SRC = REPO / "src"


def names(script: str) -> set[str]:
    return {str(p.relative_to(SRC / "ergorl")) for p in package_dependencies(REPO / "workflow/scripts" / script, SRC)}


def test_direct_transitive_and_package_init_imports():
    clips = names("clips.py")
    assert {"data/clips.py", "data/amass.py", "smpl/model.py", "smpl/motion.py", "rates.py", "jobs.py",
            "__init__.py", "data/__init__.py"} <= clips
    assert not any(name.startswith(("sim/", "risk/", "embedded/")) for name in clips)


def test_the_modules_the_issue_found_missing_are_tracked():
    humanoids = names("humanoids.py")
    assert {"sim/humanoid.py", "sim/walker.py", "sim/arena.py", "sim/gains.py", "body/norms.py"} <= humanoids
    assert "sim/retarget.py" not in humanoids  # building bodies does not run the IK
    assert {"sim/references.py", "sim/contacts.py", "data/clips.py", "smpl/skeleton.py"} <= names("retarget.py")


def test_lazy_and_relative_imports(tmp_path):
    pkg = tmp_path / "ergorl"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from . import y\n")
    (pkg / "a" / "y.py").write_text("def f():\n    from ergorl.a.z import g\n")
    (pkg / "a" / "z.py").write_text("g = 1\n")
    (pkg / "unused.py").write_text("")
    script = tmp_path / "script.py"
    script.write_text("from ergorl.a.x import *\nimport os\n")
    found = {p.relative_to(tmp_path).as_posix() for p in package_dependencies(script, tmp_path)}
    assert found == {"ergorl/__init__.py", "ergorl/a/__init__.py", "ergorl/a/x.py", "ergorl/a/y.py", "ergorl/a/z.py"}


def test_every_rule_script_resolves(tmp_path):
    for script in sorted((REPO / "workflow/scripts").glob("*.py")):
        deps = package_dependencies(script, SRC)
        assert deps and all(Path(p).is_file() for p in deps), script.name
