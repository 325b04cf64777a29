"""train.py under torchrun (DistributedDataParallel, gloo on CPU): sharded data order, rank-0 outputs, resume."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import REPO, compose_train

from runner.checkpoint import atomic_torch_save, load_checkpoint
from runner.distributed import EpochSampler
from runner.train_loop import train


# ------------------------------------------------------------------------------ sampler (fast)
def test_epoch_sampler_one_process_is_the_whole_permutation():
    """Properties, not the seed formula: a permutation, a pure function of (seed, epoch), new per epoch and
    per seed, and ``start`` skips exactly the first batches (what exact resume needs)."""
    perm = list(EpochSampler(50, 3, 2))
    assert sorted(perm) == list(range(50)) and perm != list(range(50))
    assert perm == list(EpochSampler(50, 3, 2))
    assert perm != list(EpochSampler(50, 3, 3)) and perm != list(EpochSampler(50, 4, 2))
    assert list(EpochSampler(50, 3, 2, start=16)) == perm[16:] and len(EpochSampler(50, 3, 2, start=16)) == 34


@pytest.mark.parametrize("n,world", [(120, 2), (121, 2), (50, 3), (7, 4)])
def test_epoch_sampler_shards_are_disjoint_equal_and_deterministic(n, world):
    perm = list(EpochSampler(n, 0, 5))
    shards = [list(EpochSampler(n, 0, 5, rank=r, world_size=world)) for r in range(world)]
    per = n // world
    assert all(len(s) == per == len(EpochSampler(n, 0, 5, rank=r, world_size=world)) for r, s in enumerate(shards))
    flat = [i for s in shards for i in s]
    assert len(set(flat)) == len(flat) == per * world  # disjoint, remainder dropped
    assert sorted(flat) == sorted(perm[: per * world])  # a partition of the same epoch permutation
    assert shards == [list(EpochSampler(n, 0, 5, rank=r, world_size=world)) for r in range(world)]  # pure function
    # ``start`` counts within the rank's slice: a resumed loader continues where the rank stopped
    for r in range(world):
        assert list(EpochSampler(n, 0, 5, start=min(2, per), rank=r, world_size=world)) == shards[r][min(2, per):]
    assert list(EpochSampler(n, 0, 6, rank=0, world_size=world)) != shards[0] or per <= 1  # a new order per epoch


def test_epoch_sampler_rejects_a_bad_rank():
    with pytest.raises(ValueError, match="rank must be in"):
        EpochSampler(10, 0, rank=2, world_size=2)


def test_resume_refuses_another_world_size(synthetic_data_dir, tmp_path, one_thread):
    cfg = ["experiment=smoke", "preprocess=none", f"paths.data_dir={synthetic_data_dir}", "progress=false"]
    train(compose_train([*cfg, f"output_dir={tmp_path}", "steps=1"]))
    path = tmp_path / "checkpoints" / "last.pt"
    ck = load_checkpoint(path)
    assert "world_size" not in ck and "rng_per_rank" not in ck  # single-process checkpoints are as before
    atomic_torch_save({**ck, "world_size": 2}, path)
    with pytest.raises(ValueError, match=r"WORLD_SIZE=2; resuming it exactly needs the same number of processes \(now 1\)"):
        train(compose_train([*cfg, f"output_dir={tmp_path}", "steps=2", "resume=true"]))


# ------------------------------------------------------------------------- torchrun, 2 x gloo
def _torchrun(run_dir: Path | None, data_dir: Path, tmp: Path, *overrides: str, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "ARGUS_LOG_DIR": str(tmp / "outputs"), "HYDRA_FULL_ERROR": "0", "OMP_NUM_THREADS": "1"}
    env.pop("WORLD_SIZE", None)
    args = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", "train.py",
            "experiment=smoke", "preprocess=none", f"paths.data_dir={data_dir}", "progress=false", "batch_size=16",
            "+debug.record_sample_indices=true", *([f"hydra.run.dir={run_dir}"] if run_dir else []), *overrides]
    return subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]


def _check_disjoint(recs: list[dict], frames: int) -> None:
    for r in recs:
        a, b = r["indices"]
        assert len(a) == len(b) == 16 and not set(a) & set(b), r
    for ep in {r["epoch"] for r in recs}:  # within an epoch no frame is drawn twice, by any rank
        seen = [i for r in recs if r["epoch"] == ep for ix in r["indices"] for i in ix]
        assert len(seen) == len(set(seen)) and all(0 <= i < frames for i in seen)


def test_torchrun_two_processes_on_cpu(synthetic_data_dir, tmp_path):
    # 6 x 20 = 120 frames: 60 per rank, 3 batches of 16 per epoch, so 6 steps cross an epoch boundary
    # no hydra.run.dir: each process resolves its own timestamped directory; only rank 0's may appear
    r = _torchrun(None, synthetic_data_dir, tmp_path, "steps=6", "save_freq=100")
    assert r.returncode == 0, r.stderr[-4000:]
    runs = list((tmp_path / "outputs").glob("*/*"))
    assert len(runs) == 1, runs
    run = runs[0]
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["last.pt"]
    ck = load_checkpoint(run / "checkpoints" / "last.pt")
    assert ck["step"] == 6 and ck["world_size"] == 2 and len(ck["rng_per_rank"]) == 2
    assert (ck["epoch"], ck["batch_in_epoch"]) == (1, 3)
    m = _jsonl(run / "metrics.jsonl")  # written once (rank 0), loss averaged over ranks
    assert [x["step"] for x in m] == list(range(1, 7)) and all(math.isfinite(x["loss"]) for x in m)
    recs = _jsonl(run / "sample_indices.jsonl")
    assert [x["step"] for x in recs] == list(range(1, 7)) and [x["epoch"] for x in recs] == [0, 0, 0, 1, 1, 1]
    _check_disjoint(recs, 120)
    assert sorted(os.listdir(run)) == [".hydra", "checkpoints", "metrics.jsonl", "pretrained_model", "sample_indices.jsonl", "train.log"]


@pytest.mark.slow
def test_torchrun_resume_reproduces_the_loss_curve(synthetic_data_dir, tmp_path):
    full = tmp_path / "full"
    r = _torchrun(full, synthetic_data_dir, tmp_path, "steps=5", "save_freq=100")
    assert r.returncode == 0, r.stderr[-4000:]
    cut = tmp_path / "cut"
    r = _torchrun(cut, synthetic_data_dir, tmp_path, "steps=5", "save_freq=2", "debug.interrupt_after_step=3")
    assert r.returncode != 0 and "TrainingInterrupted" in r.stderr
    assert load_checkpoint(cut / "checkpoints" / "last.pt")["step"] == 2
    r = _torchrun(cut, synthetic_data_dir, tmp_path, "steps=5", "save_freq=2", "resume=true")
    assert r.returncode == 0, r.stderr[-4000:]
    assert [x["loss"] for x in _jsonl(cut / "metrics.jsonl")] == [x["loss"] for x in _jsonl(full / "metrics.jsonl")]
    a, b = load_checkpoint(full / "checkpoints" / "last.pt"), load_checkpoint(cut / "checkpoints" / "last.pt")
    for k in a["model"]:
        torch.testing.assert_close(a["model"][k], b["model"][k], rtol=0, atol=0)


# ------------------------------------------------------------------ periodic closed-loop evaluation
def test_eval_during_training_runs_and_writes_results(bench_dataset_root, tmp_path, one_thread):
    """``eval_freq`` with ``env=tabletop``: one tiny evaluation mid-run, its table under ``eval/step_N``."""
    out = tmp_path / "run"
    res = train(compose_train([
        "experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=none", "env=tabletop",
        "env.regions=[a]", "env.episodes_per_region=1", "env.max_steps=2", "env.videos_per_region=0",
        "steps=2", "eval_freq=2", "batch_size=8", "progress=false", f"output_dir={out}"]))
    assert res["steps"] == 2 and res["policy"].training  # training mode restored after the evaluation
    runs = sorted(p.name for p in (out / "eval").iterdir())
    assert runs == ["step_0000002"]
    table = json.loads((out / "eval" / "step_0000002" / "results.json").read_text())
    assert set(table["successes"]) == {"a"} and table["episodes_per_region"] == 1
    assert (out / "eval" / "step_0000002" / "results.md").exists()
