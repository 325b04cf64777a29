"""The training loop behind ``train.py``: data, policy, AdamW + cosine warmup, EMA, checkpoints, resume.

Exact resume: a checkpoint holds model, optimizer, LR scheduler, EMA, the position in the data
order (epoch, batch) and every RNG the loop uses (torch CPU/CUDA, numpy, python). The data order
is a pure function of (seed, epoch) and the DataLoader draws worker seeds from its own generator,
so a run resumed from step k replays steps k+1.. exactly as the uninterrupted run did.
Checkpoints are written atomically (temporary file + ``os.replace``). The schedule, EMA, RNG capture, checkpoint
payload and metrics log are :mod:`training.engine`'s, shared with the VGGT trainer.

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

import logging
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn

from policies.base import with_policy_defaults
from runner.build import _instantiate, build
from runner.datasets import ensure_dataset
from policies.weights import load_weights, policy_state_dict
from runner.checkpoint import CHECKPOINT_FORMAT, atomic_torch_save, check_signature, code_version, config_hash, load_checkpoint, rng_state
from runner.distributed import Dist, EpochSampler, available_cores, init_distributed
from runner.export import export_pretrained
from policies.features import batch_to_device
from training.engine import EMA, MetricsLog, lr_schedule, restore_training_state, seed_everything, training_state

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
    from tqdm.auto import tqdm

    steps = int(cfg.steps)
    if steps < 1:
        raise ValueError(f"steps must be >= 1; got {steps}")
    if (cfg.get("final_eval") or {}).get("enabled") and cfg.get("env") is None:
        raise ValueError("final_eval.enabled=true needs a benchmark to evaluate in (env=tabletop, dataset=tabletop); got env=none")
    dist, device = init_distributed(str(cfg.device), float(cfg.get("dist_timeout_min") or 120))
    try:
        return _train(cfg, dist, device, steps, tqdm)
    finally:
        dist.close()


def _train(cfg: DictConfig, dist: Dist, device: torch.device, steps: int, tqdm) -> dict[str, Any]:
    if dist.enabled:  # every rank uses rank 0's output_dir (each Hydra process resolves its own)
        from omegaconf import open_dict

        with open_dict(cfg):
            cfg.output_dir = dist.broadcast(str(cfg.output_dir))
        if not dist.main:
            logging.getLogger("argus").setLevel(logging.WARNING)
    out_dir = Path(str(cfg.output_dir))
    if dist.main:
        out_dir.mkdir(parents=True, exist_ok=True)
    ckpt_dir = out_dir / "checkpoints"
    last = ckpt_dir / "last.pt"
    seed_everything(int(cfg.seed))
    if not cfg.get("value_checks", True):  # inputs come from a checked dataset: no host sync per call
        from argus.checks import set_value_checks

        set_value_checks(False)
    if dist.main:  # the dataset is made here, explicitly, by one process (build only opens it)
        ensure_dataset(cfg.dataset)
    dist.barrier()
    if cfg.get("cache") and cfg.cache.get("enabled"):
        from runner.view_cache import ensure_cache

        if dist.main:  # one process writes the cache; the others wait for it
            ensure_cache(cfg)
        dist.barrier()
        cfg = ensure_cache(cfg, build=False)
    built = build(cfg, device)
    policy, dataset, signature = built["policy"], built["dataset"], built["signature"]
    bs = int(cfg.batch_size)
    per_rank = EpochSampler.per_rank(len(dataset), dist.world_size)
    if per_rank < bs:
        if dist.enabled:
            raise ValueError(f"batch_size (per process) must be <= the dataset's {len(dataset)} frames / WORLD_SIZE "
                             f"{dist.world_size} = {per_rank}; got {bs}")
        raise ValueError(f"batch_size must be <= the dataset's {len(dataset)} frames; got {bs}")
    batches_per_epoch = per_rank // bs

    params = [p for p in policy.parameters() if p.requires_grad]
    o = cfg.optim
    optimizer = torch.optim.AdamW(params, lr=float(o.lr), betas=tuple(o.betas), eps=float(o.eps), weight_decay=float(o.weight_decay))
    scheduler = lr_schedule(optimizer, str(o.scheduler), int(o.warmup_steps), steps)  # diffusers get_scheduler's values
    ema = EMA(params, decay=float(cfg.ema.decay), use_ema_warmup=True, power=float(cfg.ema.power)) if cfg.ema.enabled else None

    step, epoch, batch_in_epoch, run_id, train_seconds = 0, 0, 0, None, 0.0
    metrics = MetricsLog(out_dir / "metrics.jsonl", active=dist.main)
    record = bool(cfg.get("debug", {}).get("record_sample_indices", False))  # +debug.record_sample_indices=true
    indices = MetricsLog(out_dir / "sample_indices.jsonl", active=dist.main)  # per step, every rank's dataset indices
    resume_from = cfg.get("checkpoint_path") or (last if cfg.resume and last.exists() else None)
    if cfg.resume and resume_from is None:
        log.warning("resume=true but %s does not exist; starting from scratch", last)
    if resume_from is not None:
        ckpt = load_checkpoint(resume_from, map_location="cpu")
        check_signature(with_policy_defaults(ckpt["signature"]), with_policy_defaults(signature), resume_from)
        load_weights(policy, ckpt["model"], resume_from)
        ck_world = int(ckpt.get("world_size", 1))
        if ck_world != dist.world_size:
            raise ValueError(f"checkpoint {resume_from} was trained with WORLD_SIZE={ck_world}; resuming it exactly needs "
                             f"the same number of processes (now {dist.world_size})")
        step, epoch, batch_in_epoch = restore_training_state(  # optimizer, scheduler, EMA (shadows stay on device), RNG
            ckpt, optimizer, scheduler, ema, rng=ckpt["rng_per_rank"][dist.rank] if dist.enabled else ckpt["rng"])
        run_id, train_seconds = ckpt.get("run_id"), float(ckpt.get("train_seconds", 0.0))
        log.info("resumed from %s at step %d", resume_from, step)
    for f in (metrics, indices):  # a fresh run starts them anew; a resumed one drops lines past its checkpoint
        f.reset(step if resume_from is not None else None)
    if dist.enabled:
        if resume_from is None:  # per-rank noise/timestep draws (a resumed run restored each rank's RNG above)
            seed_everything(int(cfg.seed) + 7919 * dist.rank)
        from torch.nn.parallel import DistributedDataParallel

        unused = cfg.get("ddp", {}).get("find_unused_parameters", "auto")
        if unused == "auto":  # e.g. DDA's rotation head gets no gradient on data without yaw (dataset.yaw_dim null)
            unused = bool(getattr(built["policy_config"], "ddp_find_unused_parameters", False))
        model: nn.Module = DistributedDataParallel(
            policy, device_ids=[device.index] if device.type == "cuda" else None, find_unused_parameters=bool(unused))
    else:
        model = policy

    logger = _instantiate(cfg.logger, "logger") if cfg.get("logger") is not None and dist.main else None
    if logger is not None:
        logger.start(OmegaConf.to_container(cfg, resolve=True), str(out_dir), run_id)

    workers = int(cfg.num_workers)
    cores = available_cores()
    if workers > max(cores - 1, 0):
        log.warning("num_workers=%d but this process may use %d CPU core(s): using %d loader workers", workers, cores,
                    max(cores - 1, 0))
        workers = max(cores - 1, 0)

    def loader(ep: int, start: int):
        if start >= batches_per_epoch:
            ep, start = ep + 1, 0
        sampler = EpochSampler(len(dataset), int(cfg.seed), ep, start * bs, dist.rank, dist.world_size)
        dl = torch.utils.data.DataLoader(
            dataset, batch_size=bs, sampler=sampler, drop_last=True, num_workers=workers,
            pin_memory=device.type == "cuda",
            generator=torch.Generator().manual_seed(int(cfg.seed) + ep + 1_000_003 * dist.rank),
            persistent_workers=False)
        return ep, start, iter(dl)

    def save(path: Path, keep: Path | None = None) -> None:
        rngs = dist.all_gather(rng_state()) if dist.enabled else None  # a collective: every rank calls save()
        if dist.main:
            ck = {
                "format": CHECKPOINT_FORMAT,
                **training_state(step, epoch, batch_in_epoch, policy_state_dict(policy), optimizer, scheduler, ema),
                "signature": signature,
                "config": OmegaConf.to_container(cfg, resolve=True), "run_id": getattr(logger, "run_id", None),
                "train_seconds": train_seconds + time.perf_counter() - t0,  # wall time in the loop, over resumes
                "commit": commit, "dirty": dirty, "config_hash": config_hash(OmegaConf.to_container(cfg, resolve=True)),
                "dataset_frames": len(dataset), "samples_seen": step * bs * dist.world_size,
            }
            if dist.enabled:
                ck.update(world_size=dist.world_size, rng_per_rank=rngs)
            atomic_torch_save(ck, path)
            export_pretrained(policy, out_dir / "pretrained_model", ema)  # LeRobot's format (EMA weights)
            if keep is not None:  # for evaluation only (learning curves): no optimizer / scheduler / RNG state
                atomic_torch_save({k: v for k, v in ck.items() if k not in ("optimizer", "scheduler", "rng", "rng_per_rank")}, keep)
        dist.barrier()

    now = code_version()
    commit = (ckpt.get("commit") if resume_from is not None else None) or now  # the code that began the run
    # protocol hook: True unless one clean commit ran the whole run (uncommitted edits, or a resume under other code)
    dirty = (bool(ckpt.get("dirty", True)) if resume_from is not None else False) or commit is None \
        or commit.endswith("+dirty") or now != commit
    epoch, batch_in_epoch, it = loader(epoch, batch_in_epoch)
    policy.train()
    losses: list[float] = []
    interrupt = cfg.get("debug", {}).get("interrupt_after_step")
    t0, samples, start_step = time.perf_counter(), 0, step
    pbar = tqdm(total=steps, initial=step, disable=not (cfg.progress and dist.main), desc="train", dynamic_ncols=True)
    with metrics:
        while step < steps:
            try:
                batch = next(it)
            except StopIteration:
                epoch, batch_in_epoch, it = loader(epoch + 1, 0)
                batch = next(it)
            if record:
                idx = dist.all_gather(batch["index"].tolist())
                indices.write({"step": step + 1, "epoch": epoch, "indices": idx})
            batch = batch_to_device(batch, device)
            loss, info = model(batch)
            loss_all = dist.mean(loss)  # what is logged; the same on every rank, so all ranks stop together
            if not torch.isfinite(loss_all):
                raise FloatingPointError(f"loss is {float(loss_all)} at step {step + 1}; lower optim.lr or check the data")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            gnorm = torch.nn.utils.clip_grad_norm_(params, float(o.grad_clip_norm)) if o.grad_clip_norm else None
            optimizer.step()
            scheduler.step()
            if ema is not None:
                ema.step(params)
            step += 1
            batch_in_epoch += 1
            samples += bs * dist.world_size
            if step == start_step + COST_PROBE_STEPS and dist.main:
                warn_cost(device, steps - step, (time.perf_counter() - t0) / COST_PROBE_STEPS, str(cfg.get("device")) == "cpu",
                          bool(cfg.get("allow_slow", False)))
            rec = {"step": step, "loss": float(loss_all.detach()), "lr": scheduler.get_last_lr()[0]}
            if gnorm is not None:
                rec["grad_norm"] = float(gnorm)
            losses.append(rec["loss"])
            metrics.write(rec)
            pbar.update(1)
            if step % int(cfg.log_freq) == 0 or step == steps:
                sps = samples / max(time.perf_counter() - t0, 1e-9)
                pbar.set_postfix(loss=f"{rec['loss']:.4f}", sps=f"{sps:.1f}")
                if logger is not None:
                    logger.log({"train/loss": rec["loss"], "train/lr": rec["lr"], "train/samples_per_s": sps}, step)
            kept = bool(cfg.get("keep_freq")) and step % int(cfg.keep_freq) == 0
            if step % int(cfg.save_freq) == 0 or step == steps or kept:
                save(last, ckpt_dir / f"step_{step:07d}.pt" if kept else None)
            if cfg.eval_freq and step % int(cfg.eval_freq) == 0 and cfg.get("env") is not None:
                if dist.main:
                    from runner.closed_loop import evaluate_during_training

                    res = evaluate_during_training(policy, ema, params, cfg, out_dir / "eval" / f"step_{step:07d}",
                                                   tuple(signature["image_size"]))
                    if logger is not None:
                        logger.log({f"eval/{k}": v for k, v in res.items()}, step)
                    policy.train()
                dist.barrier()
            if interrupt is not None and step == int(interrupt):
                pbar.close()
                raise TrainingInterrupted(f"interrupted after step {step} (debug.interrupt_after_step)")
    pbar.close()
    elapsed = time.perf_counter() - t0
    result = None
    if (cfg.get("final_eval") or {}).get("enabled") and dist.main:  # the run's closed-loop result, exactly as eval.py would compute it
        from runner.closed_loop import final_evaluation

        result = final_evaluation(cfg, last, out_dir / "eval_final")
        if logger is not None:
            logger.log({"eval/success_mean": result.mean(), **{f"eval/success_{r}": v for r, v in result.rates().items()}}, step)
    dist.barrier()
    if logger is not None:
        logger.finish()
    return {"losses": losses, "output_dir": str(out_dir), "checkpoint": str(last), "steps": step,
            "samples_per_s": samples / max(elapsed, 1e-9), "policy": policy, "result": result}
