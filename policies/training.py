"""The training loop behind ``train.py``: data, policy, AdamW + cosine warmup, EMA, checkpoints, resume.

Exact resume: a checkpoint holds model, optimizer, LR scheduler, EMA, the position in the data
order (epoch, batch) and every RNG the loop uses (torch CPU/CUDA, numpy, python). The data order
is a pure function of (seed, epoch) and the DataLoader draws worker seeds from its own generator,
so a run resumed from step k replays steps k+1.. exactly as the uninterrupted run did.
Checkpoints are written atomically (temporary file + ``os.replace``).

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

import json
import logging
import math
import os
import random
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import nn

from policies.common import ACTION, STATE
from policies.factory import batch_to_device, compute_stats, dataset_image_size, delta_timestamps, make_policy
from policies.preprocess import ArgusPreprocess, Preprocess

log = logging.getLogger("argus.train")

CHECKPOINT_FORMAT = "argus-policy-checkpoint/1"


class TrainingInterrupted(RuntimeError):
    """Raised by ``debug.interrupt_after_step`` to simulate a killed run (tests)."""


# --------------------------------------------------------------------------------------- data
class EpochSampler(torch.utils.data.Sampler[int]):
    """Random permutation per epoch, a pure function of (seed, epoch), starting at ``start``.

    With ``world_size > 1`` rank ``r`` takes ``perm[r::world_size]`` truncated to
    ``n // world_size`` indices (disjoint across ranks, equally long); ``start`` counts within
    that slice. ``world_size=1`` is the whole permutation, as before.
    """

    def __init__(self, n: int, seed: int, epoch: int = 0, start: int = 0, rank: int = 0, world_size: int = 1) -> None:
        self.n, self.seed, self.epoch, self.start = int(n), int(seed), int(epoch), int(start)
        self.rank, self.world_size = int(rank), int(world_size)
        if self.world_size < 1 or not 0 <= self.rank < self.world_size:
            raise ValueError(f"rank must be in [0, world_size); got rank={rank}, world_size={world_size}")

    @staticmethod
    def per_rank(n: int, world_size: int) -> int:
        return int(n) if world_size == 1 else int(n) // int(world_size)

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
        perm = torch.randperm(self.n, generator=g)
        if self.world_size > 1:
            perm = perm[self.rank:self.per_rank(self.n, self.world_size) * self.world_size:self.world_size]
        yield from perm[self.start:].tolist()

    def __len__(self) -> int:
        return self.per_rank(self.n, self.world_size) - self.start


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError:
        raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N'; got {name!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name} but CUDA is not available here; use device=cpu or device=auto")
    return dev


# --------------------------------------------------------------------------------- distributed
class Dist:
    """The torchrun process group as the loop sees it (``world_size == 1``: plain single process)."""

    def __init__(self, rank: int = 0, local_rank: int = 0, world_size: int = 1, owns_group: bool = False) -> None:
        self.rank, self.local_rank, self.world_size, self.owns_group = rank, local_rank, world_size, owns_group

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        if self.enabled:
            torch.distributed.barrier()

    def all_gather(self, obj: Any) -> list[Any]:
        if not self.enabled:
            return [obj]
        out: list[Any] = [None] * self.world_size
        torch.distributed.all_gather_object(out, obj)
        return out

    def broadcast(self, obj: Any) -> Any:
        if not self.enabled:
            return obj
        box = [obj]
        torch.distributed.broadcast_object_list(box, src=0)
        return box[0]

    def mean(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return x
        x = x.detach().clone()
        torch.distributed.all_reduce(x)
        return x / self.world_size

    def close(self) -> None:
        if self.owns_group and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()
            self.owns_group = False


def init_distributed(device_name: str) -> tuple[Dist, torch.device]:
    """From torchrun's env (``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK``): join the group, pick the device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Dist(), resolve_device(device_name)
    rank, local_rank = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    dev = resolve_device(device_name)
    if dev.type == "cuda":
        if local_rank >= torch.cuda.device_count():
            raise ValueError(f"LOCAL_RANK={local_rank} but only {torch.cuda.device_count()} CUDA devices are visible; "
                             "use --nproc_per_node <= the GPU count")
        dev = torch.device("cuda", local_rank)
        torch.cuda.set_device(dev)
    backend = "nccl" if dev.type == "cuda" else "gloo"
    owns = not torch.distributed.is_initialized()
    if owns:
        torch.distributed.init_process_group(backend=backend, device_id=dev if dev.type == "cuda" else None)
    return Dist(rank, local_rank, world, owns), dev


def open_dataset_meta(dcfg: DictConfig):
    """Dataset metadata, generating the synthetic dataset first when configured and missing."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    root = Path(str(dcfg.root))
    if not (root / "meta" / "info.json").exists():
        gen = dcfg.get("generate")
        if gen is not None and gen.get("kind") == "bench":
            from argus.bench.dataset import GenerateConfig, generate

            log.info("generating %d %s/%s demonstrations at %d px in %s", int(gen.episodes), dcfg.task, dcfg.regime,
                     int(gen.image_size), root)
            generate(GenerateConfig(task=str(dcfg.task), regime=str(dcfg.regime), episodes=int(gen.episodes), root=str(root),
                                    repo_id=str(dcfg.repo_id), seed=int(gen.get("seed", 0)), image_size=int(gen.image_size)))
        elif gen is not None and gen.get("kind", "synthetic") == "synthetic":
            from policies.synthetic import make_synthetic_dataset

            log.info("generating synthetic dataset at %s", root)
            make_synthetic_dataset(root, episodes=int(gen.episodes), steps=int(gen.steps), image_size=tuple(gen.image_size),
                                   cameras=tuple(dcfg.cameras), regime=str(dcfg.get("regime", "fixed")), seed=int(gen.seed),
                                   repo_id=str(dcfg.repo_id))
        else:
            hint = dcfg.get("hint") or "python -m argus.bench.generate task=<task> regime=<fixed|diverse> episodes=<N> root=<dir>"
            raise ValueError(f"dataset.root must be a LeRobot dataset; got {str(root)!r} (no meta/info.json). Write one with: {hint}")
    return LeRobotDatasetMetadata(str(dcfg.repo_id), root=root)


def _instantiate(node: DictConfig, name: str) -> Any:
    """``hydra.utils.instantiate`` with a one-line ValueError naming the config group on failure."""
    from hydra.errors import InstantiationException

    try:
        return instantiate(node)
    except InstantiationException as e:
        cause = e.__cause__ or e
        if isinstance(cause, ValueError):
            raise ValueError(f"{name}: {cause}") from None
        raise ValueError(f"{name} config could not be built ({type(cause).__name__}: {cause})") from None


def build(cfg: DictConfig, device: torch.device | None = None) -> dict[str, Any]:
    """Dataset (with delta_timestamps), preprocessing and policy from a composed config."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if cfg.get("cache") and cfg.cache.get("enabled"):
        from argus.cache import ensure_cache

        cfg = ensure_cache(cfg)
    meta = open_dataset_meta(cfg.dataset)
    preprocess: Preprocess = _instantiate(cfg.preprocess, "preprocess")
    if not isinstance(preprocess, Preprocess):
        raise ValueError(f"preprocess must build a policies.preprocess.Preprocess; got {type(preprocess).__name__}")
    if str(cfg.policy.get("_target_", "")).endswith("DDAConfig") and preprocess.name not in ("none", "argus"):
        raise ValueError(f"policy=dda needs preprocess=none (sensor depth) or preprocess=argus (aligned cloud); got preprocess={preprocess.name}")
    preprocess.check_features(meta.features, dataset=f"dataset {cfg.dataset.root}")
    pcfg = _instantiate(cfg.policy, "policy")
    dts = delta_timestamps(pcfg, preprocess, meta.fps, meta.features)
    kwargs = {"depth_output_unit": "m"} if any(k.startswith("observation.depth.") for k in dts) else {}
    in_memory = cfg.dataset.get("in_memory", "auto")
    if in_memory not in ("auto", True, False):
        raise ValueError(f"dataset.in_memory must be auto, true or false; got {in_memory!r}")
    dataset = None
    if in_memory is not False:
        from policies.data import InMemoryFrames, can_load_in_memory

        plain = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), **kwargs)
        if in_memory is True or can_load_in_memory(plain, list(dts)):
            dataset = InMemoryFrames(plain, dts)
    if dataset is None:
        dataset = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), delta_timestamps=dts, **kwargs)
    if cfg.get("precompute_views") and isinstance(preprocess, ArgusPreprocess):
        from policies.data import InMemoryFrames, precompute_views

        if not isinstance(dataset, InMemoryFrames):
            raise ValueError("precompute_views=true needs the dataset in memory (dataset.in_memory=auto|true and an image dataset)")
        precompute_views(dataset, preprocess.to(device or "cpu"), progress=bool(cfg.get("progress", True)))
    state_dim = int(meta.features[STATE]["shape"][0])
    action_dim = int(meta.features[ACTION]["shape"][0])
    image_size = dataset_image_size(meta.features, preprocess.cameras)
    stats = compute_stats(plain if in_memory is not False else dataset, pcfg)
    policy = make_policy(pcfg, preprocess, state_dim, action_dim, image_size, stats)
    if device is not None:
        policy.to(device)
    signature = {
        "policy": OmegaConf.to_container(cfg.policy, resolve=True),
        "preprocess": OmegaConf.to_container(cfg.preprocess, resolve=True),
        "state_dim": state_dim, "action_dim": action_dim, "image_size": list(image_size),
    }
    return {"dataset": dataset, "meta": meta, "preprocess": preprocess, "policy_config": pcfg, "policy": policy,
            "signature": signature, "cfg": cfg}


def rebuild_policy(signature: Mapping[str, Any]) -> nn.Module:
    """The policy a checkpoint's ``signature`` describes (weights still to be loaded)."""
    preprocess = instantiate(OmegaConf.create(signature["preprocess"]))
    pcfg = instantiate(OmegaConf.create(signature["policy"]))
    return make_policy(pcfg, preprocess, signature["state_dim"], signature["action_dim"], tuple(signature["image_size"]))


# --------------------------------------------------------------------------------- checkpoints
def rng_state() -> dict[str, Any]:
    st = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    if torch.cuda.is_available():
        st["cuda"] = torch.cuda.get_rng_state_all()
    return st


def set_rng_state(st: Mapping[str, Any]) -> None:
    torch.set_rng_state(st["torch"])
    np.random.set_state(st["numpy"])
    random.setstate(st["python"])
    if "cuda" in st and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(st["cuda"])


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """``torch.save`` to a temporary sibling, fsync, then ``os.replace`` (never a torn file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        torch.save(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = []
        for k in sorted(set(a) | set(b)):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in a or k not in b:
                out.append(f"{key}: {a.get(k, '<missing>')!r} vs {b.get(k, '<missing>')!r}")
            else:
                out += _diff(a[k], b[k], key)
        return out
    return [] if a == b else [f"{prefix}: {a!r} vs {b!r}"]


def check_signature(stored: Mapping[str, Any], current: Mapping[str, Any], path: str | Path) -> None:
    """ValueError listing what differs between a checkpoint's config and the current one."""
    diffs = _diff(stored, current)
    if diffs:
        shown = "; ".join(diffs[:6]) + (f"; ... ({len(diffs) - 6} more)" if len(diffs) > 6 else "")
        raise ValueError(f"checkpoint {path} was trained with another config (checkpoint vs now): {shown}. "
                         "Use the same policy/preprocess/dataset overrides, or a new output_dir.")


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and sanity-check a checkpoint file (ValueError with the reason if it is not one of ours)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint must be an existing file; got {str(path)!r}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means "not a checkpoint"
        raise ValueError(f"checkpoint {path} could not be read ({type(e).__name__}: {e})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {path} is not an ARGUS policy checkpoint (expected format {CHECKPOINT_FORMAT!r})")
    return ckpt


def load_weights(policy: nn.Module, state: Mapping[str, Any], path: str | Path) -> None:
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        first = str(e).splitlines()[0:3]
        raise ValueError(f"checkpoint {path} does not fit this policy (another config?): {' '.join(first)}") from None


# ---------------------------------------------------------------------------------- training
COST_PROBE_STEPS = 5
"""Steps timed before the run's cost is estimated (see :func:`warn_cost`)."""


def available_cores() -> int:
    """CPU cores this process may run on (affinity-aware)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def warn_cost(device: torch.device, remaining_steps: int, seconds_per_step: float) -> str:
    """Log what the rest of the run will cost; on a CPU a long run also gets the pointer to the CPU recipe."""
    hours = remaining_steps * seconds_per_step / 3600
    msg = f"{seconds_per_step:.2f} s/step on {device.type}: the remaining {remaining_steps} steps take about {hours:.1f} h"
    if device.type == "cpu" and hours > 2:
        msg += (". This preset is sized for a GPU; on a CPU-only machine train the CPU recipe instead: "
                "python train.py experiment=cpu preprocess=<none|argus|kyc|vista_depth> (about 45 min)")
        log.warning(msg)
    else:
        log.info(msg)
    return msg


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _truncate_metrics(path: Path, step: int) -> None:
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln).get("step", 0) <= step]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(ln + "\n" for ln in keep))
    os.replace(tmp, path)


def train(cfg: DictConfig) -> dict[str, Any]:
    """Run (or resume) training as configured; returns ``{"losses", "output_dir", "checkpoint", ...}``."""
    from diffusers.optimization import get_scheduler
    from diffusers.training_utils import EMAModel
    from tqdm.auto import tqdm

    steps = int(cfg.steps)
    if steps < 1:
        raise ValueError(f"steps must be >= 1; got {steps}")
    dist, device = init_distributed(str(cfg.device))
    try:
        return _train(cfg, dist, device, steps, get_scheduler, EMAModel, tqdm)
    finally:
        dist.close()


def _train(cfg: DictConfig, dist: Dist, device: torch.device, steps: int, get_scheduler, EMAModel, tqdm) -> dict[str, Any]:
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
    scheduler = get_scheduler(str(o.scheduler), optimizer=optimizer, num_warmup_steps=int(o.warmup_steps), num_training_steps=steps)
    ema = EMAModel(params, decay=float(cfg.ema.decay), use_ema_warmup=True, power=float(cfg.ema.power)) if cfg.ema.enabled else None

    step, epoch, batch_in_epoch, run_id, train_seconds = 0, 0, 0, None, 0.0
    metrics_path = out_dir / "metrics.jsonl"
    record = bool(cfg.get("debug", {}).get("record_sample_indices", False))  # +debug.record_sample_indices=true
    samples_path = out_dir / "sample_indices.jsonl"  # per step, every rank's dataset indices (tests of sharding)
    resume_from = cfg.get("checkpoint_path") or (last if cfg.resume and last.exists() else None)
    if cfg.resume and resume_from is None:
        log.warning("resume=true but %s does not exist; starting from scratch", last)
    if resume_from is not None:
        ckpt = load_checkpoint(resume_from, map_location="cpu")
        check_signature(ckpt["signature"], signature, resume_from)
        load_weights(policy, ckpt["model"], resume_from)
        optimizer.load_state_dict(ckpt["optimizer"])
        scheduler.load_state_dict(ckpt["scheduler"])
        if ema is not None and ckpt.get("ema") is not None:
            ema.load_state_dict(ckpt["ema"])
            ema.to(device)
        ck_world = int(ckpt.get("world_size", 1))
        if ck_world != dist.world_size:
            raise ValueError(f"checkpoint {resume_from} was trained with WORLD_SIZE={ck_world}; resuming it exactly needs "
                             f"the same number of processes (now {dist.world_size})")
        step, epoch, batch_in_epoch, run_id = ckpt["step"], ckpt["epoch"], ckpt["batch_in_epoch"], ckpt.get("run_id")
        train_seconds = float(ckpt.get("train_seconds", 0.0))
        set_rng_state(ckpt["rng_per_rank"][dist.rank] if dist.enabled else ckpt["rng"])
        if dist.main:
            _truncate_metrics(metrics_path, step)
            _truncate_metrics(samples_path, step)
        log.info("resumed from %s at step %d", resume_from, step)
    elif dist.main:
        for path in (metrics_path, samples_path):
            if path.exists():
                path.unlink()
    if dist.enabled:
        if resume_from is None:  # per-rank noise/timestep draws (a resumed run restored each rank's RNG above)
            seed_everything(int(cfg.seed) + 7919 * dist.rank)
        from torch.nn.parallel import DistributedDataParallel

        unused = cfg.get("ddp", {}).get("find_unused_parameters", "auto")
        if unused == "auto":  # DDA's rotation head gets no gradient on data without yaw (dataset.yaw_dim null)
            unused = str(cfg.policy.get("_target_", "")).endswith("DDAConfig")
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

    def save(path: Path) -> None:
        rngs = dist.all_gather(rng_state()) if dist.enabled else None  # a collective: every rank calls save()
        if dist.main:
            ck = {
                "format": CHECKPOINT_FORMAT, "step": step, "epoch": epoch, "batch_in_epoch": batch_in_epoch,
                "model": policy.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                "ema": ema.state_dict() if ema is not None else None, "rng": rng_state(), "signature": signature,
                "config": OmegaConf.to_container(cfg, resolve=True), "run_id": getattr(logger, "run_id", None),
                "train_seconds": train_seconds + time.perf_counter() - t0,  # wall time in the loop, over resumes
            }
            if dist.enabled:
                ck.update(world_size=dist.world_size, rng_per_rank=rngs)
            atomic_torch_save(ck, path)
        dist.barrier()

    epoch, batch_in_epoch, it = loader(epoch, batch_in_epoch)
    policy.train()
    losses: list[float] = []
    interrupt = cfg.get("debug", {}).get("interrupt_after_step")
    t0, samples, start_step = time.perf_counter(), 0, step
    pbar = tqdm(total=steps, initial=step, disable=not (cfg.progress and dist.main), desc="train", dynamic_ncols=True)
    with open(metrics_path, "a") if dist.main else open(os.devnull, "w") as mf:
        while step < steps:
            try:
                batch = next(it)
            except StopIteration:
                epoch, batch_in_epoch, it = loader(epoch + 1, 0)
                batch = next(it)
            if record:
                idx = dist.all_gather(batch["index"].tolist())
                if dist.main:
                    with open(samples_path, "a") as sf:
                        sf.write(json.dumps({"step": step + 1, "epoch": epoch, "indices": idx}) + "\n")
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
                warn_cost(device, steps - step, (time.perf_counter() - t0) / COST_PROBE_STEPS)
            rec = {"step": step, "loss": float(loss_all.detach()), "lr": scheduler.get_last_lr()[0]}
            if gnorm is not None:
                rec["grad_norm"] = float(gnorm)
            losses.append(rec["loss"])
            mf.write(json.dumps(rec) + "\n")
            mf.flush()
            pbar.update(1)
            if step % int(cfg.log_freq) == 0 or step == steps:
                sps = samples / max(time.perf_counter() - t0, 1e-9)
                pbar.set_postfix(loss=f"{rec['loss']:.4f}", sps=f"{sps:.1f}")
                if logger is not None:
                    logger.log({"train/loss": rec["loss"], "train/lr": rec["lr"], "train/samples_per_s": sps}, step)
            if step % int(cfg.save_freq) == 0 or step == steps:
                save(last)
            if cfg.eval_freq and step % int(cfg.eval_freq) == 0 and cfg.get("env") is not None:
                if dist.main:
                    from policies.evaluation import evaluate_during_training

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
    if logger is not None:
        logger.finish()
    elapsed = time.perf_counter() - t0
    return {"losses": losses, "output_dir": str(out_dir), "checkpoint": str(last), "steps": step,
            "samples_per_s": samples / max(elapsed, 1e-9), "policy": policy}
