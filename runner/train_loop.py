"""The training loop behind ``train.py``: data, policy, AdamW + cosine warmup, EMA, checkpoints, resume.

Exact resume: a checkpoint holds model, optimizer, LR scheduler, EMA, the position in the data
order (epoch, batch) and every RNG the loop uses (torch CPU/CUDA, numpy, python). The data order
is a pure function of (seed, epoch) and the DataLoader draws worker seeds from its own generator,
so a run resumed from step k replays steps k+1.. exactly as the uninterrupted run did.
Checkpoints are written atomically (temporary file + ``os.replace``) by :func:`runner.checkpoint.save_training_checkpoint`,
the head described by its LeRobot config (as ``pretrained_model/config.json``). The schedule, EMA, RNG capture and
metrics log are :mod:`training.engine`'s, shared with the VGGT trainer. The run's objects come built
(:meth:`runner.run.Run.from_config`, the one reader of the config): :func:`fit` takes a :class:`~runner.run.Run`.

Multi-GPU / multi-process: launch the same script with ``torchrun`` (``WORLD_SIZE>1`` in the
environment), e.g. ``torchrun --standalone --nproc_per_node=4 train.py <overrides>``. Each process
joins the process group (NCCL on CUDA, gloo on CPU), uses device ``cuda:$LOCAL_RANK`` (or the CPU
with ``device=cpu``) and trains the policy wrapped in ``DistributedDataParallel`` (gradients
averaged across processes). Nothing is rescaled: ``batch_size`` is **per process** (global batch
= ``batch_size * WORLD_SIZE``) and ``optim.lr``, ``steps``, ``warmup_steps`` mean what they mean
in one process; adjust them yourself. Each process takes a disjoint slice
(``perm[rank::world_size]``, the remainder dropped) of the same per-epoch permutation, so
``(epoch, batch_in_epoch)`` names the same global position on every rank and exact resume works
with the same ``WORLD_SIZE`` (a checkpoint records it and refuses another). Only rank 0 writes
checkpoints, ``metrics.jsonl`` (loss averaged over ranks), the logger and the progress bar; the
checkpoint holds every rank's RNG state. Periodic evaluation runs on rank 0 while the others
wait. All processes need the same filesystem view of the dataset and ``output_dir``. DDP's unused-parameter
search is on for DDA heads and off otherwise; ``+ddp.find_unused_parameters=true|false`` overrides.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from tqdm.auto import tqdm

from policies.base import config_dict
from policies.features import batch_to_device
from policies.weights import check_reconstruction, load_weights
from runner.checkpoint import LoopState, RunRecord, check_policy_config, code_version, load_checkpoint, rng_state, \
    save_training_checkpoint
from runner.closed_loop import evaluate_during_training, final_evaluation
from runner.distributed import EpochSampler, init_distributed
from runner.export import export_pretrained
from runner.run import Run, check_config
from training.engine import MetricsLog, restore_training_state, seed_everything

__all__ = ["COST_PROBE_STEPS", "TrainingInterrupted", "fit", "train", "warn_cost"]

log = logging.getLogger("argus.train")


class TrainingInterrupted(RuntimeError):
    """Raised by ``debug.interrupt_after_step`` to simulate a killed run (tests)."""



COST_PROBE_STEPS = 5
"""Steps timed before the run's cost is estimated (see :func:`warn_cost`)."""


CPU_RECIPE = "python train.py experiment=cpu preprocess=<argus|none|kyc|vista_depth> (30-45 min on 2 cores)"
MAX_CPU_HOURS = 24.0
"""Past this estimate a run on a CPU that did not ask for one stops (``allow_slow=true`` keeps it going)."""


def warn_cost(device: torch.device, remaining_steps: int, seconds_per_step: float, chose_cpu: bool = False,
              allow_slow: bool = False) -> str:
    """Log what the rest of the run will cost; on a CPU a long run also gets the pointer to the CPU recipe,
    unless the config asked for the CPU itself (``device: cpu``, as the CPU recipes do). ValueError (the run stops,
    naming the CPU recipe) when such a run would take more than :data:`MAX_CPU_HOURS`, unless ``allow_slow``."""
    hours = remaining_steps * seconds_per_step / 3600
    msg = f"{seconds_per_step:.2f} s/step on {device.type}: the remaining {remaining_steps} steps take about {hours:.1f} h"
    if device.type == "cpu" and hours > MAX_CPU_HOURS and not chose_cpu and not allow_slow:
        raise ValueError(f"{msg} on this CPU, more than a day: this preset is sized for a GPU. Train the CPU recipe instead: "
                         f"{CPU_RECIPE}; or pass allow_slow=true to run this one anyway")
    if device.type == "cpu" and hours > 2 and not chose_cpu:
        msg += (". This preset is sized for a GPU; on a CPU-only machine train the CPU recipe instead: "
                f"{CPU_RECIPE}")
        log.warning(msg)
    else:
        log.info(msg)
    return msg


def train(cfg: DictConfig) -> dict[str, Any]:
    """Run (or resume) training as configured; returns ``{"losses", "output_dir", "checkpoint", ...}``."""
    check_config(cfg)  # before any process group
    dist, device = init_distributed(str(cfg.device), float(cfg.get("dist_timeout_min") or 120))
    try:
        return fit(Run.from_config(cfg, dist, device))
    finally:
        dist.close()


def fit(run: Run) -> dict[str, Any]:
    """Train ``run`` to ``run.settings.steps`` (from its checkpoint when ``run.resume_from``), saving, evaluating and
    logging as its settings say; then its final evaluation. Returns the losses, paths, speed and the policy."""
    s, dist = run.settings, run.dist
    state, record = _resume(run)
    model = _wrap(run, fresh=run.resume_from is None)
    if run.logger is not None:
        run.logger.start(run.record, str(run.out_dir), record.run_id)
    metrics = MetricsLog(run.out_dir / "metrics.jsonl", active=dist.main)
    indices = MetricsLog(run.out_dir / "sample_indices.jsonl", active=dist.main)  # per step, every rank's dataset indices
    for f in (metrics, indices):  # a fresh run starts them anew; a resumed one drops lines past its checkpoint
        f.reset(state.step if run.resume_from is not None else None)
    state.epoch, state.batch_in_epoch, it = _loader(run, state.epoch, state.batch_in_epoch)
    run.policy.train()
    losses: list[float] = []
    t0, samples, start_step = time.perf_counter(), 0, state.step
    pbar = tqdm(total=s.steps, initial=state.step, disable=not (s.progress and dist.main), desc="train", dynamic_ncols=True)
    with metrics:
        while state.step < s.steps:
            try:
                batch = next(it)
            except StopIteration:
                state.epoch, state.batch_in_epoch, it = _loader(run, state.epoch + 1, 0)
                batch = next(it)
            if s.record_sample_indices:
                indices.write({"step": state.step + 1, "epoch": state.epoch, "indices": dist.all_gather(batch["index"].tolist())})
            rec = _train_step(run, model, batch, state.step + 1)
            state.step += 1
            state.batch_in_epoch += 1
            samples += s.batch_size * dist.world_size
            if state.step == start_step + COST_PROBE_STEPS and dist.main:
                warn_cost(run.device, s.steps - state.step, (time.perf_counter() - t0) / COST_PROBE_STEPS, s.chose_cpu, s.allow_slow)
            losses.append(rec["loss"])
            metrics.write(rec)
            pbar.update(1)
            if state.step % s.log_freq == 0 or state.step == s.steps:
                sps = samples / max(time.perf_counter() - t0, 1e-9)
                pbar.set_postfix(loss=f"{rec['loss']:.4f}", sps=f"{sps:.1f}")
                if run.logger is not None:
                    run.logger.log({"train/loss": rec["loss"], "train/lr": rec["lr"], "train/samples_per_s": sps}, state.step)
            kept = bool(s.keep_freq) and state.step % s.keep_freq == 0
            if state.step % s.save_freq == 0 or state.step == s.steps or kept:
                seconds = state.train_seconds + time.perf_counter() - t0  # wall time in the loop, over resumes
                _save(run, dataclasses.replace(state, train_seconds=seconds), record,
                      run.last.parent / f"step_{state.step:07d}.pt" if kept else None)
            if s.eval_freq and state.step % s.eval_freq == 0 and run.eval_env is not None:
                _evaluate(run, state.step)
            if s.interrupt_after_step is not None and state.step == s.interrupt_after_step:
                pbar.close()
                raise TrainingInterrupted(f"interrupted after step {state.step} (debug.interrupt_after_step)")
    pbar.close()
    elapsed = time.perf_counter() - t0
    result = _final_evaluation(run, state.step)
    return {"losses": losses, "output_dir": str(run.out_dir), "checkpoint": str(run.last), "steps": state.step,
            "samples_per_s": samples / max(elapsed, 1e-9), "policy": run.policy, "result": result}


def _resume(run: Run) -> tuple[LoopState, RunRecord]:
    """The loop's start (step 0, or the checkpoint's position with every state restored) and what its checkpoints
    record; a checkpoint of another head config, reconstruction or WORLD_SIZE is refused (ValueError)."""
    dist, path, ckpt = run.dist, run.resume_from, {}
    state = LoopState()
    if path is not None:
        ckpt = load_checkpoint(path, map_location="cpu")
        check_policy_config(ckpt["policy_config"], config_dict(run.policy.config), path)
        check_reconstruction(ckpt.get("reconstruction"), run.policy, path)
        load_weights(run.policy, ckpt["model"], path)
        ck_world = int(ckpt.get("world_size", 1))
        if ck_world != dist.world_size:
            raise ValueError(f"checkpoint {path} was trained with WORLD_SIZE={ck_world}; resuming it exactly needs "
                             f"the same number of processes (now {dist.world_size})")
        state.step, state.epoch, state.batch_in_epoch = restore_training_state(  # optimizer, scheduler, EMA, RNG
            ckpt, run.optimizer, run.scheduler, run.ema, rng=ckpt["rng_per_rank"][dist.rank] if dist.enabled else ckpt["rng"])
        state.train_seconds = float(ckpt.get("train_seconds", 0.0))
        log.info("resumed from %s at step %d", path, state.step)
    now = code_version()
    commit = ckpt.get("commit") or now  # the code that began the run
    # protocol hook: True unless one clean commit ran the whole run (uncommitted edits, or a resume under other code)
    dirty = (bool(ckpt.get("dirty", True)) if path is not None else False) or commit is None \
        or commit.endswith("+dirty") or now != commit
    return state, RunRecord(config=run.record, commit=commit, dirty=dirty, dataset_frames=len(run.dataset),
                            batch_size=run.settings.batch_size, world_size=dist.world_size, run_id=ckpt.get("run_id"))


def _wrap(run: Run, fresh: bool) -> nn.Module:
    """The module the loop calls: the policy, or under DDP the policy in ``DistributedDataParallel`` (a ``fresh`` run
    first seeds each rank's noise / timestep draws apart; a resumed one restored each rank's RNG)."""
    dist = run.dist
    if not dist.enabled:
        return run.policy
    if fresh:
        seed_everything(run.settings.seed + 7919 * dist.rank)
    return DistributedDataParallel(run.policy, device_ids=[run.device.index] if run.device.type == "cuda" else None,
                                   find_unused_parameters=run.find_unused)


def _loader(run: Run, ep: int, start: int) -> tuple[int, int, Iterator]:
    """``(epoch, batch, iterator)`` from batch ``start`` of epoch ``ep`` (the next epoch's start past its end)."""
    s, dist = run.settings, run.dist
    if start >= EpochSampler.per_rank(len(run.dataset), dist.world_size) // s.batch_size:
        ep, start = ep + 1, 0
    sampler = EpochSampler(len(run.dataset), s.seed, ep, start * s.batch_size, dist.rank, dist.world_size)
    dl = torch.utils.data.DataLoader(
        run.dataset, batch_size=s.batch_size, sampler=sampler, drop_last=True, num_workers=s.num_workers,
        pin_memory=run.device.type == "cuda", generator=torch.Generator().manual_seed(s.seed + ep + 1_000_003 * dist.rank),
        persistent_workers=False)
    return ep, start, iter(dl)


def _train_step(run: Run, model: nn.Module, batch: dict[str, Any], step: int) -> dict[str, float]:
    """One optimizer step (and EMA update) on ``batch``; the metrics record of ``step`` (loss averaged over ranks)."""
    batch = batch_to_device(batch, run.device)
    loss, _ = model(batch)
    loss_all = run.dist.mean(loss)  # what is logged; the same on every rank, so all ranks stop together
    if not torch.isfinite(loss_all):
        raise FloatingPointError(f"loss is {float(loss_all)} at step {step}; lower optim.lr or check the data")
    run.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    clip = run.settings.grad_clip_norm
    gnorm = torch.nn.utils.clip_grad_norm_(run.params, clip) if clip else None
    run.optimizer.step()
    run.scheduler.step()
    if run.ema is not None:
        run.ema.step(run.params)
    rec = {"step": step, "loss": float(loss_all.detach()), "lr": run.scheduler.get_last_lr()[0]}
    if gnorm is not None:
        rec["grad_norm"] = float(gnorm)
    return rec


def _save(run: Run, state: LoopState, record: RunRecord, keep: Path | None = None) -> None:
    """``last.pt`` (and ``keep``, weights only) and ``pretrained_model/`` (LeRobot's format, EMA weights), by rank 0;
    a collective: every rank calls it."""
    dist = run.dist
    rngs = dist.all_gather(rng_state()) if dist.enabled else None
    if dist.main:
        record.run_id = getattr(run.logger, "run_id", None)
        save_training_checkpoint(run.last, run.policy, run.optimizer, run.scheduler, run.ema, state, record, rngs, keep)
        export_pretrained(run.policy, run.out_dir / "pretrained_model", run.ema)
    dist.barrier()


def _evaluate(run: Run, step: int) -> None:
    """Periodic closed-loop evaluation of the EMA weights by rank 0 (the others wait), logged as ``eval/*``."""
    if run.dist.main:
        res = evaluate_during_training(run.policy, run.ema, run.params, run.eval_env, run.eval_method,
                                       run.out_dir / "eval" / f"step_{step:07d}")
        if run.logger is not None:
            run.logger.log({f"eval/{k}": v for k, v in res.items()}, step)
        run.policy.train()
    run.dist.barrier()


def _final_evaluation(run: Run, step: int):
    """The run's closed-loop result from ``last.pt``, exactly as eval.py computes it (None when off); closes the logger."""
    result = None
    if run.final is not None and run.dist.main:
        result = final_evaluation(run.final, run.last, run.out_dir / "eval_final")
        if run.logger is not None:
            run.logger.log({"eval/success_mean": result.mean(), **{f"eval/success_{r}": v for r, v in result.rates().items()}}, step)
    run.dist.barrier()
    if run.logger is not None:
        run.logger.finish()
    return result
