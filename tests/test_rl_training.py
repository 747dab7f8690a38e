"""Rule train_policy on the smoke results: a trained policy's files, and SIGKILL + resume."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from test_workflow import SNAKEMAKE, snakemake

pytestmark = pytest.mark.slow

TARGET = "results/rl/spo/seed_1/model.zip"
CHECKPOINT = Path("results/rl/checkpoints/spo/seed_1/model.zip")
TOTAL = 3584  # 7 rollouts of 4 x 128 steps, a checkpoint at each rollout start (config/smoke.yaml)


@pytest.fixture(scope="module")
def workdir(smoke_workdir, tmp_path_factory) -> Path:
    """A copy of the smoke run (training adds files the other tests must not see)."""
    copy = tmp_path_factory.mktemp("training") / "run"
    shutil.copytree(smoke_workdir, copy, symlinks=True, ignore=shutil.ignore_patterns(".snakemake"))
    shutil.rmtree(copy / Path(TARGET).parent)  # built by the smoke run's `all`: the kill test trains it afresh
    (copy / "resume.yaml").write_text(f"rl:\n  train:\n    total_timesteps: {TOTAL}\n")
    return copy


def test_a_job_killed_mid_run_resumes_from_its_checkpoint(workdir):
    args = [SNAKEMAKE, "--cores", "1", "--workflow-profile", "profiles/default", TARGET,
            "--configfile", "config/smoke.yaml", "resume.yaml"]
    env = {**os.environ, "PYTHONPATH": str(workdir / "src")}
    job = subprocess.Popen(args, cwd=workdir, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           start_new_session=True)
    deadline = time.time() + 300
    while not (workdir / CHECKPOINT).exists() and job.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    assert (workdir / CHECKPOINT).exists(), "no checkpoint was written"
    os.killpg(job.pid, signal.SIGKILL)
    job.wait()
    assert not (workdir / TARGET).exists()
    snakemake(workdir, "--unlock", "--configfile", "config/smoke.yaml", "resume.yaml")
    snakemake(workdir, TARGET, "--rerun-incomplete", "--configfile", "config/smoke.yaml", "resume.yaml")
    log = (workdir / "logs/rl/train_policy/spo_seed_1.log").read_text()
    assert "resumed from the checkpoint at" in log
    resumed_at = int(log.split("resumed from the checkpoint at ")[1].split()[0])
    assert 0 < resumed_at < TOTAL
    progress = pd.read_csv(workdir / "results/rl/spo/seed_1/progress.csv")
    steps = progress["time/total_timesteps"]
    assert steps.is_monotonic_increasing and steps.max() == TOTAL
    assert steps.min() <= resumed_at  # the segment before the kill is kept (its last row: the checkpoint's step)
    assert "rollout/success_rate" not in progress  # survival is not Table 1's success: named apart
    assert {"train/kl_prior", "rollout/ep_rew_mean", "train/approx_kl", "rollout/survived_rate",
            "rollout/mu_hat_mean", "rollout/rho_hat_mean"} <= set(progress.columns)
    assert progress["rollout/survived_rate"].dropna().between(0, 1).all()
    assert progress["rollout/mu_hat_mean"].dropna().between(0, 1).all()
    assert not (workdir / CHECKPOINT).parent.exists()  # removed once the job finished
    for name in ("model.zip", "vecnormalize.pkl"):
        assert (workdir / "results/rl/spo/seed_1" / name).stat().st_size > 0
    events = list((workdir / "results/rl/spo/seed_1/tensorboard").glob("events.out.tfevents.*"))
    assert len(events) == 2 and all(e.stat().st_size > 0 for e in events)  # one per training segment


def test_the_trained_policy_loads_and_acts_in_the_env(workdir):
    from stable_baselines3.common.vec_env import VecNormalize

    from ergorl.configfile import load_config
    from ergorl.rl.build import make_vec_env
    from ergorl.rl.kl_ppo import PriorKLPPO
    from ergorl.rl.settings import EnvArtifacts, EnvConfig

    snakemake(workdir, "results/rl/proposed/seed_0/model.zip", "--configfile", "config/smoke.yaml")
    config = load_config(workdir / "config/smoke.yaml")
    folder = workdir / "results/rl/proposed/seed_0"
    venv = VecNormalize.load(str(folder / "vecnormalize.pkl"),
                             make_vec_env("proposed", 2, 0, config, EnvArtifacts.under(workdir)))
    venv.training = False
    model = PriorKLPPO.load(folder / "model.zip", env=venv, device="cpu")
    assert model.num_timesteps == config["rl"]["train"]["total_timesteps"] and model.kl_beta == config["rl"]["methods"]["proposed"]["kl_beta"]
    obs = venv.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (2, 28) and abs(actions).max() < 1.0  # near-zero initial residual, little training
    # the policy contract in model.zip: this config's env loads it, other residual bounds are refused by name
    from ergorl.rl.build import make_batch
    from ergorl.rl.trained import PolicyContract, PolicyContractMismatch, load_trained_policy

    cfg = EnvConfig.of(config)
    batch = make_batch("proposed", 1, config, EnvArtifacts.under(workdir), risk=False)
    load_trained_policy(folder / "model.zip", "proposed", len(batch.stats.mean), PolicyContract.of_batch(batch, cfg.risk_spec))
    wider = make_batch("proposed", 1, config, EnvArtifacts.under(workdir), risk=False,
                       residual_bound_rad={**cfg.env.residual_bound_rad, "knee": 0.4})
    with pytest.raises(PolicyContractMismatch, match=r"residual_bound_rad\.knee: 0\.\d+ \(policy\) vs 0\.4 \(here\)"):
        load_trained_policy(folder / "model.zip", "proposed", len(wider.stats.mean), PolicyContract.of_batch(wider, cfg.risk_spec))


def test_an_uninterrupted_run_is_reproducible(workdir, tmp_path):
    import torch

    from ergorl.configfile import load_config
    from ergorl.rl.settings import EnvArtifacts
    from ergorl.rl.training import PolicyOutputs, train_policy

    config = load_config(workdir / "config/smoke.yaml")
    models = [train_policy(config, "ppo", 2, PolicyOutputs.under(tmp_path / str(k), "ppo", 2), EnvArtifacts.under(workdir),
                           prior_path=workdir / "results/prior/prior.pt") for k in range(2)]
    for a, b in zip(models[0].policy.state_dict().values(), models[1].policy.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    first, second = (pd.read_csv(tmp_path / str(k) / "rl/ppo/seed_2/progress.csv") for k in range(2))
    assert first["rollout/ep_rew_mean"].equals(second["rollout/ep_rew_mean"])


def test_the_warm_start_clones_the_static_optimisation(workdir, tmp_path):
    """rl.train.warm_start: so: the policy's mean action imitates the static optimisation's u
    (held-out MSE well below the targets' own mean square) before PPO's first update."""
    from ergorl.configfile import load_config
    from ergorl.rl.build import make_vec_env
    from ergorl.rl.settings import EnvArtifacts
    from ergorl.rl.training import PolicyOutputs, train_policy
    from ergorl.rl.warm_start import BehaviourCloning, collect
    from ergorl.static_optimisation.files import load_offsets

    config = load_config(workdir / "config/smoke.yaml")
    offsets = load_offsets(workdir / "results/so/offsets.npz")
    assert any(abs(o).max() > 0 for o in offsets.offsets.values())  # the smoke SO moved some clip
    config["rl"]["train"] |= {"total_timesteps": 512, "warm_start": "so", "bc": {"steps": 1024, "epochs": 30}}
    model = train_policy(config, "proposed", 3, PolicyOutputs.under(tmp_path, "proposed", 3), EnvArtifacts.under(workdir),
                         prior_path=workdir / "results/prior/prior.pt",
                         static_offsets_path=workdir / "results/so/offsets.npz")
    demos = collect(make_vec_env("proposed", 4, 7, config, EnvArtifacts.under(workdir), monitor=False), offsets, 512)
    predicted, _ = model.predict(demos.obs, deterministic=True)
    error = float(((predicted - demos.actions) ** 2).mean())
    assert error < 0.5 * float((demos.actions ** 2).mean())  # far closer to SO's u than to the demonstration (u = 0)
    with pytest.raises(Exception, match="static optimisation file"):
        train_policy(config, "proposed", 4, PolicyOutputs.under(tmp_path, "proposed", 4), EnvArtifacts.under(workdir),
                     prior_path=workdir / "results/prior/prior.pt")
    with pytest.raises(Exception, match="rl.train.bc: unknown keys"):
        BehaviourCloning.from_config({"step": 10})
