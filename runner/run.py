"""A training run's objects, built once from the composed config: the one place that reads ``train.py``'s ``cfg``.

:meth:`Run.from_config` makes the dataset (and the canonical-view cache), the preprocessing and the head
(:func:`runner.build.build`), the optimizer, LR schedule and EMA, the logger and the loop's settings; the
loop (:func:`runner.train_loop.fit`) and the evaluations take these objects and small dataclasses, not ``cfg``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from torch import nn

from argus.checks import set_value_checks
from runner.build import _instantiate, build
from runner.closed_loop import FinalEval
from runner.datasets import ensure_dataset
from runner.distributed import Dist, EpochSampler, available_cores
from runner.view_cache import ensure_cache
from training.engine import EMA, lr_schedule, seed_everything

__all__ = ["LoopSettings", "Run", "check_config"]

log = logging.getLogger("argus.train")


@dataclass(frozen=True)
class LoopSettings:
    """How the loop runs: ``steps`` in all, ``batch_size`` per process, the data order's ``seed``, gradient clipping
    (None: off), how often it logs / saves / keeps ``step_<N>.pt`` / evaluates (0: never), the loader's workers, and
    ``interrupt_after_step`` / ``record_sample_indices`` (tests). ``chose_cpu`` / ``allow_slow``: :func:`warn_cost`."""

    steps: int
    batch_size: int
    seed: int
    grad_clip_norm: float | None
    log_freq: int
    save_freq: int
    keep_freq: int = 0
    eval_freq: int = 0
    num_workers: int = 0
    progress: bool = True
    chose_cpu: bool = False
    allow_slow: bool = False
    interrupt_after_step: int | None = None
    record_sample_indices: bool = False


@dataclass
class Run:
    """Everything a training run needs, built: see :meth:`from_config`.

    ``record``: the composed config, resolved and plain (checkpoints and the logger record it); ``resume_from``:
    the checkpoint to continue from (None: a fresh run); ``eval_env`` / ``eval_method``: the periodic evaluation's
    env node and name (None: no env); ``final``: the final evaluation (None: off); ``find_unused``: DDP's search."""

    dist: Dist
    device: torch.device
    out_dir: Path
    dataset: Any
    policy: nn.Module
    params: list[nn.Parameter]
    optimizer: torch.optim.Optimizer
    scheduler: Any
    ema: EMA | None
    logger: Any | None
    settings: LoopSettings
    record: dict[str, Any]
    resume_from: Path | None = None
    eval_env: dict[str, Any] | None = None
    eval_method: str = "policy"
    final: FinalEval | None = None
    find_unused: bool = False

    @property
    def last(self) -> Path:
        """The exact-resume checkpoint, ``<out_dir>/checkpoints/last.pt``."""
        return self.out_dir / "checkpoints" / "last.pt"

    @classmethod
    def from_config(cls, cfg: DictConfig, dist: Dist, device: torch.device) -> Run:
        """Build the run ``cfg`` describes (rank 0 makes the dataset and the cache, the others wait for it)."""
        check_config(cfg)
        if dist.enabled:  # every rank uses rank 0's output_dir (each Hydra process resolves its own)
            with open_dict(cfg):
                cfg.output_dir = dist.broadcast(str(cfg.output_dir))
            if not dist.main:
                logging.getLogger("argus").setLevel(logging.WARNING)
        out_dir = Path(str(cfg.output_dir))
        if dist.main:
            out_dir.mkdir(parents=True, exist_ok=True)
        seed_everything(int(cfg.seed))  # before the head is built: its initial weights
        if not cfg.get("value_checks", True):  # inputs come from a checked dataset: no host sync per call
            set_value_checks(False)
        cfg = _prepare_data(cfg, dist)
        built = build(cfg, device)
        policy, dataset = built["policy"], built["dataset"]
        settings = _settings(cfg)
        _check_batch(len(dataset), settings.batch_size, dist)
        params = [p for p in policy.parameters() if p.requires_grad]
        o = cfg.optim
        optimizer = torch.optim.AdamW(params, lr=float(o.lr), betas=tuple(o.betas), eps=float(o.eps), weight_decay=float(o.weight_decay))
        scheduler = lr_schedule(optimizer, str(o.scheduler), int(o.warmup_steps), settings.steps)  # diffusers get_scheduler's values
        ema = EMA(params, decay=float(cfg.ema.decay), use_ema_warmup=True, power=float(cfg.ema.power)) if cfg.ema.enabled else None
        unused = cfg.get("ddp", {}).get("find_unused_parameters", "auto")
        if unused == "auto":  # e.g. DDA's rotation head gets no gradient on data without yaw (dataset.yaw_dim null)
            unused = bool(getattr(built["policy_config"], "ddp_find_unused_parameters", False))
        env = OmegaConf.to_container(cfg.env, resolve=True) if cfg.get("env") is not None else None
        return cls(
            dist=dist, device=device, out_dir=out_dir, dataset=dataset, policy=policy, params=params, optimizer=optimizer,
            scheduler=scheduler, ema=ema, settings=settings, record=OmegaConf.to_container(cfg, resolve=True),
            logger=_instantiate(cfg.logger, "logger") if cfg.get("logger") is not None and dist.main else None,
            resume_from=_resume_from(cfg, out_dir / "checkpoints" / "last.pt"), eval_env=env,
            eval_method=str(cfg.get("task_name", "policy")), find_unused=bool(unused),
            final=FinalEval.from_config(cfg) if (cfg.get("final_eval") or {}).get("enabled") else None)


def check_config(cfg: DictConfig) -> None:
    """ValueError for a config no run can follow (checked before any process group or file)."""
    steps = int(cfg.steps)
    if steps < 1:
        raise ValueError(f"steps must be >= 1; got {steps}")
    if (cfg.get("final_eval") or {}).get("enabled") and cfg.get("env") is None:
        raise ValueError("final_eval.enabled=true needs a benchmark to evaluate in (env=tabletop, dataset=tabletop); got env=none")


def _prepare_data(cfg: DictConfig, dist: Dist) -> DictConfig:
    """Make the dataset (and, with ``cache.enabled``, the canonical-view cache) in one process; the config that
    trains on them (the cache's, which points the dataset at it)."""
    if dist.main:  # the dataset is made here, explicitly, by one process (build only opens it)
        ensure_dataset(cfg.dataset)
    dist.barrier()
    if cfg.get("cache") and cfg.cache.get("enabled"):
        if dist.main:  # one process writes the cache; the others wait for it
            ensure_cache(cfg)
        dist.barrier()
        cfg = ensure_cache(cfg, build=False)
    return cfg


def _settings(cfg: DictConfig) -> LoopSettings:
    workers, cores = int(cfg.num_workers), available_cores()
    if workers > max(cores - 1, 0):
        log.warning("num_workers=%d but this process may use %d CPU core(s): using %d loader workers", workers, cores,
                    max(cores - 1, 0))
        workers = max(cores - 1, 0)
    debug = cfg.get("debug", {})
    interrupt = debug.get("interrupt_after_step")
    return LoopSettings(
        steps=int(cfg.steps), batch_size=int(cfg.batch_size), seed=int(cfg.seed),
        grad_clip_norm=float(cfg.optim.grad_clip_norm) if cfg.optim.grad_clip_norm else None,
        log_freq=int(cfg.log_freq), save_freq=int(cfg.save_freq), keep_freq=int(cfg.get("keep_freq") or 0),
        eval_freq=int(cfg.eval_freq or 0), num_workers=workers, progress=bool(cfg.progress),
        chose_cpu=str(cfg.get("device")) == "cpu", allow_slow=bool(cfg.get("allow_slow", False)),
        interrupt_after_step=None if interrupt is None else int(interrupt),
        record_sample_indices=bool(debug.get("record_sample_indices", False)))  # +debug.record_sample_indices=true


def _check_batch(frames: int, bs: int, dist: Dist) -> None:
    per_rank = EpochSampler.per_rank(frames, dist.world_size)
    if per_rank < bs:
        if dist.enabled:
            raise ValueError(f"batch_size (per process) must be <= the dataset's {frames} frames / WORLD_SIZE "
                             f"{dist.world_size} = {per_rank}; got {bs}")
        raise ValueError(f"batch_size must be <= the dataset's {frames} frames; got {bs}")


def _resume_from(cfg: DictConfig, last: Path) -> Path | None:
    if cfg.get("checkpoint_path"):
        return Path(str(cfg.checkpoint_path))
    if cfg.resume and not last.exists():
        log.warning("resume=true but %s does not exist; starting from scratch", last)
    return last if cfg.resume and last.exists() else None
