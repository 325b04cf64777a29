"""Processes and data order: the per-epoch sampler, the torchrun process group, the device.

Multi-GPU / multi-process: launch ``train.py`` with ``torchrun`` (``WORLD_SIZE>1`` in the
environment), e.g. ``torchrun --standalone --nproc_per_node=4 train.py <overrides>``. Each process
joins the process group (NCCL on CUDA, gloo on CPU), uses device ``cuda:$LOCAL_RANK`` (or the CPU
with ``device=cpu``). Each process takes a disjoint slice (``perm[rank::world_size]``, the
remainder dropped) of the same per-epoch permutation, so ``(epoch, batch_in_epoch)`` names the
same global position on every rank and exact resume works with the same ``WORLD_SIZE``.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterator
from typing import Any

import torch

__all__ = ["EpochSampler", "Dist", "available_cores", "init_distributed", "resolve_device"]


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


def init_distributed(device_name: str, timeout_min: float = 120.0) -> tuple[Dist, torch.device]:
    """From torchrun's env (``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK``): join the group, pick the device.

    ``timeout_min``: how long a collective waits. The other ranks wait at a barrier while rank 0
    evaluates in closed loop (periodic and final evaluation, minutes to an hour), longer than the
    process group's default (10 min for NCCL), which would kill them mid-evaluation."""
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
        if not float(timeout_min) > 0:
            raise ValueError(f"timeout_min must be > 0 minutes; got {timeout_min}")
        torch.distributed.init_process_group(backend=backend, device_id=dev if dev.type == "cuda" else None,
                                             timeout=datetime.timedelta(minutes=float(timeout_min)))
    return Dist(rank, local_rank, world, owns), dev


def available_cores() -> int:
    """CPU cores this process may run on (affinity-aware)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
