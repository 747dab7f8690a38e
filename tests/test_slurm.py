"""The smoke workflow through profiles/slurm on a real one-node SLURM cluster (scripts/local_slurm.sh).

The cluster is the one `make test` / `make test-slurm` bring up (scripts/local_slurm.sh with ...);
run alone (`pytest tests/test_slurm.py`) the test brings it up itself where it can (root, Debian) and
takes it down after. Where it cannot, it is skipped with the reason. The site profile is used as it
is; a second profile written next to the run sets only what a site would: this cluster's partition and
account (scripts/local_slurm.sh makes both "ergorl"), and a 2 s first status check instead of 40 s.
"""

from __future__ import annotations

import concurrent.futures
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from test_workflow import REPO, SNAKEMAKE, _comparable, _equal, fresh_checkout, result_files, snakemake

SCRIPT = REPO / "scripts" / "local_slurm.sh"
PARTITION = ACCOUNT = "ergorl"  # what scripts/local_slurm.sh creates
VICTIM = "retarget"  # the longest smoke job: cancelled mid-run, Snakemake must resubmit it
VICTIM_LOG = "logs/body/retarget.log"  # its script opens it first thing: the job is past start-up
SMOKE = ("all", "--configfile", "config/smoke.yaml")


def _cluster_is_up() -> bool:
    if not shutil.which("sinfo") or not shutil.which("sacct"):
        return False
    info = subprocess.run(["sinfo", "-h", "-p", PARTITION, "-o", "%a %T"], capture_output=True, text=True)
    accounting = subprocess.run(["sacct", "-n", "-X", "-j", "1"], capture_output=True, text=True)
    return info.returncode == 0 and info.stdout.split()[:1] == ["up"] and accounting.returncode == 0


@pytest.fixture(scope="module")
def cluster():
    """The local cluster: up already (make), else brought up here and taken down after, else a skip."""
    if reason := os.environ.get("ERGORL_SLURM_BROKEN"):
        pytest.fail(reason)
    if reason := os.environ.get("ERGORL_SLURM_SKIP"):
        pytest.skip(f"SLURM integration test skipped: {reason}")
    if _cluster_is_up():
        yield
        return
    check = subprocess.run([str(SCRIPT), "check"], capture_output=True, text=True)
    if check.returncode != 0:
        pytest.skip(f"SLURM cannot be brought up here: {(check.stdout + check.stderr).strip()}")
    up = subprocess.run([str(SCRIPT), "up"], capture_output=True, text=True)
    try:
        assert up.returncode == 0, f"scripts/local_slurm.sh up failed:\n{up.stdout}\n{up.stderr}"
        yield
    finally:
        subprocess.run([str(SCRIPT), "down"], capture_output=True, text=True)


def site_overlay(folder: Path) -> Path:
    """profiles/slurm's default resources with this cluster's partition and account filled in."""
    site = yaml.safe_load((REPO / "profiles/slurm/config.yaml").read_text())
    resources = {**site["default-resources"], "slurm_partition": PARTITION, "slurm_account": ACCOUNT}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.yaml").write_text(yaml.safe_dump({"default-resources": resources,
                                                         "slurm-init-seconds-before-status-checks": 2}))
    return folder


def planned_jobs(text: str) -> dict[str, dict]:
    """The jobs of a dry run: rule -> threads, mem_mb, runtime and the number of its instances
    (a wildcard rule's instances share their resources); target rules (``all``, ``train_<method>``:
    no resources of their own, never submitted) left out."""
    jobs: dict[str, dict] = {}
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", text)[1:]:
        rule = re.match(r"(?:local)?rule (\w+):", block).group(1)
        resources = re.search(r"^\s+resources: (.*)$", block, re.M)
        values = dict(item.split("=", 1) for item in resources.group(1).split(", ")) if resources else {}
        if rule == "all" or "mem_mb" not in values:
            continue
        threads = re.search(r"^\s+threads: (\d+)", block, re.M)
        job = {"threads": int(threads.group(1)) if threads else 1, "mem_mb": int(values["mem_mb"]),
               "runtime": int(values["runtime"])}
        if rule in jobs:
            assert {k: jobs[rule][k] for k in job} == job, f"{rule}: instances with other resources"
            jobs[rule]["count"] += 1
        else:
            jobs[rule] = {**job, "count": 1}
    return jobs


def rule_of(job: dict) -> str:
    """The rule of a SLURM job from its comment (``rule_<rule>``, ``_wildcards_<values>`` appended for
    a wildcard rule's instance)."""
    return re.sub(r"_wildcards_.*$", "", job["Comment"].removeprefix("rule_"))


def squeue(run_id: str) -> list[dict]:
    out = subprocess.run(["squeue", "-h", "--name", run_id, "-o", "%i|%k|%T"], capture_output=True, text=True).stdout
    return [dict(zip(("id", "comment", "state"), line.split("|"))) for line in out.splitlines() if line]


def sacct(run_id: str) -> list[dict]:
    fields = ("JobIDRaw", "Comment", "State", "AllocCPUS", "ReqMem", "Timelimit", "Account", "Partition")
    out = subprocess.run(["sacct", "-X", "-n", "-P", "--name", run_id, "-S", "now-1days", "-o", ",".join(fields)],
                         capture_output=True, text=True, check=True).stdout
    return [dict(zip(fields, line.split("|"))) for line in out.splitlines() if line]


def wait_for(condition, timeout: float, what: str, log: Path, proc: subprocess.Popen | None = None):
    """Poll ``condition`` until it returns something true; fail after ``timeout`` or when ``proc`` ended."""
    t0 = time.monotonic()
    while not (value := condition()):
        if (proc is not None and proc.poll() is not None) or time.monotonic() - t0 > timeout:
            raise AssertionError(f"{what}: not within {timeout:.0f}s (snakemake rc {proc and proc.poll()}):\n"
                                 f"{log.read_text()[-6000:]}")
        time.sleep(0.2)
    return value


def time_limit(minutes: int) -> str:
    """sacct's Timelimit for a runtime in minutes (under a day)."""
    return f"{minutes // 60:02d}:{minutes % 60:02d}:00"


def test_rules_declare_runtime_and_name_no_cluster():
    """Every rule states its wall time for a scheduler; no rule file names the cluster (profiles do)."""
    for smk in sorted((REPO / "workflow/rules").glob("*.smk")):
        text = smk.read_text()
        assert "slurm" not in text.lower(), smk.name
        for block in re.split(r"\n\s*(?=rule \w+:)", text)[1:]:
            rule = re.match(r"rule (\w+):", block).group(1)
            resources = re.search(r"resources:\n((?:\s+\w+=.*\n)+)", block)
            # a number of minutes, or a constant the rule file computes from the config (e.g. the training budget)
            assert resources and re.search(r"^\s+runtime=(\d+|[A-Z_]+)", resources.group(1), re.M), f"{smk.name}: {rule}"


def test_the_profile_plans_the_smoke_workflow(tmp_path):
    """Without a cluster: the site profile parses (plugin installed) and every job has memory and time."""
    run = fresh_checkout(tmp_path / "run")
    dry = subprocess.run([SNAKEMAKE, "--profile", "profiles/slurm", "--workflow-profile", "none", *SMOKE, "-n",
                          "--cores", "1024"], capture_output=True, text=True, cwd=run,
                         env={**os.environ, "PYTHONPATH": str(run / "src")})
    assert dry.returncode == 0, dry.stderr[-4000:]
    plan = planned_jobs(dry.stdout + dry.stderr)
    assert VICTIM in plan and len(plan) >= 10
    assert all(job["mem_mb"] >= 1000 and job["runtime"] >= 5 for job in plan.values()), plan


@pytest.mark.slurm
@pytest.mark.slow
def test_smoke_workflow_on_slurm_equals_a_local_run(cluster, tmp_path):
    t_start = time.monotonic()
    local, run = fresh_checkout(tmp_path / "local"), fresh_checkout(tmp_path / "slurm")
    profile = ["--profile", "profiles/slurm", "--profile", str(site_overlay(tmp_path / "overlay")),
               "--workflow-profile", "none"]  # the command README "Run on a cluster" gives, plus the overlay
    env = {**os.environ, "PYTHONPATH": str(run / "src")}

    # the plan; a dry run's threads are capped by --cores (1 by default), a SLURM run's are not
    dry = subprocess.run([SNAKEMAKE, *profile, *SMOKE, "-n", "--cores", "1024"], capture_output=True, text=True,
                         cwd=run, env=env)
    assert dry.returncode == 0, dry.stderr[-4000:]
    plan = planned_jobs(dry.stdout + dry.stderr)
    assert VICTIM in plan and len(plan) >= 10

    # the reference: the same smoke run, local, alongside (the SLURM run mostly waits on the scheduler)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        reference = pool.submit(snakemake, local, *SMOKE)
        log = tmp_path / "slurm-run.log"
        with log.open("w") as out:
            proc = subprocess.Popen([SNAKEMAKE, *profile, *SMOKE], stdout=out, stderr=subprocess.STDOUT, cwd=run, env=env)
        try:
            run_id = wait_for(lambda: (m := re.search(r"SLURM run ID: (\S+)", log.read_text())) and m.group(1),
                              120, "the SLURM run ID", log, proc)
            # the victim's SLURM job while its script runs (the rule's log file is open), then scancel it
            victim = wait_for(lambda: next((j["id"] for j in squeue(run_id) if j["comment"] == f"rule_{VICTIM}"
                                            and j["state"] == "RUNNING" and (run / VICTIM_LOG).exists()),
                                           None), 600, f"a running {VICTIM} job", log, proc)
            subprocess.run(["scancel", victim], check=True)
            rc = proc.wait(timeout=1200)  # about 4 min on an idle machine; 53 jobs since Table 4 (+11), over 15 min on a loaded one
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=60)
        text = log.read_text()
        assert rc == 0, text[-8000:]
        reference.result()

    # every job ran as a SLURM job: one per rule instance, plus the cancelled one, all under this run's ID
    submitted = re.findall(r"has been submitted with SLURM jobid (\d+)", text)
    jobs = wait_for(lambda: (rows := sacct(run_id)) and len(rows) == len(submitted) and rows, 60,
                    "sacct listing every submitted job", log)
    assert {j["JobIDRaw"] for j in jobs} == set(submitted)
    assert len(jobs) == sum(job["count"] for job in plan.values()) + 1, [(j["Comment"], j["State"]) for j in jobs]
    completed = [j for j in jobs if j["State"] == "COMPLETED"]
    assert sorted(rule_of(j) for j in completed) == sorted(rule for rule, job in plan.items() for _ in range(job["count"]))
    (cancelled,) = [j for j in jobs if j["State"] != "COMPLETED"]
    assert cancelled["JobIDRaw"] == victim and cancelled["State"].startswith("CANCELLED")
    assert cancelled["Comment"] == f"rule_{VICTIM}" and int(victim) < int(
        next(j["JobIDRaw"] for j in completed if j["Comment"] == f"rule_{VICTIM}"))  # resubmitted after
    # each rule's threads, mem_mb and runtime became the job's CPUs, memory and time limit
    for job in completed:
        want = plan[rule_of(job)]
        assert (int(job["AllocCPUS"]), job["ReqMem"], job["Timelimit"]) == (
            want["threads"], f"{want['mem_mb']}M", time_limit(want["runtime"])), job
        assert (job["Account"], job["Partition"]) == (ACCOUNT, PARTITION)
    assert not squeue(run_id)

    # the results equal the local run's (every file present; .png excluded as in test_workflow)
    files = result_files(local)
    assert len(files) > 50
    assert files == result_files(run)
    differing = [str(f) for f in files if f.suffix != ".png" and not _equal(_comparable(local / f), _comparable(run / f))]
    assert not differing, differing
    print(f"SLURM smoke run: {len(jobs)} SLURM jobs ({VICTIM} cancelled and resubmitted), "
          f"{time.monotonic() - t_start:.0f}s")
