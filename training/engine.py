"""The torch-only machinery both trainers share: seeds and RNG state, an EMA of parameters, the LR
schedule, exact-resume checkpoints and the ``metrics.jsonl`` log.

``runner/train_loop.py`` (the policy loop behind ``train.py``) and :mod:`training.vggt.train` (the VGGT
trainer) each keep their own loop (their data, losses, clipping and distribution differ); what they
share is here, so an exact resume means the same thing in both:

- :func:`rng_state` / :func:`set_rng_state`: python, numpy, torch CPU and every CUDA device;
- :class:`EMA`: diffusers' ``EMAModel`` reproduced in torch (same decay schedule, same state dict), so
  checkpoints written with diffusers resume bit for bit and evaluation reads ``ema["shadow_params"]``;
- :func:`lr_schedule`: ``LambdaLR`` schedules (linear warm-up + cosine decay and diffusers' other
  simple ones), the values of diffusers' ``get_scheduler`` for the same name;
- :func:`training_state` / :func:`save_checkpoint` / :func:`load_checkpoint` / :func:`restore_training_state`:
  one atomic file with step, data position, model, optimizer, scheduler, EMA and RNG;
- :class:`MetricsLog`: ``metrics.jsonl``, one JSON line per step, cut back to the checkpoint on resume.

This module imports only torch, numpy and :mod:`argus` (``tests/test_architecture.py``).
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from argus.io import atomic_torch_save, atomic_write_text

__all__ = ["EMA", "MetricsLog", "SCHEDULES", "check_format", "load_checkpoint", "lr_lambda", "lr_schedule", "read_checkpoint",
           "restore_training_state", "rng_state", "save_checkpoint", "seed_everything", "set_rng_state", "training_state", "truncate_jsonl"]


# --------------------------------------------------------------------------------------------------
# seeds and RNG state


def seed_everything(seed: int) -> None:
    """Seed python's, numpy's and torch's global generators (torch seeds every CUDA device too)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def rng_state() -> dict[str, Any]:
    """The state of every global generator a training loop draws from: ``{"torch", "numpy", "python"[, "cuda"]}``
    (``cuda``: one state per visible device, where CUDA is available)."""
    st = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    if torch.cuda.is_available():
        st["cuda"] = torch.cuda.get_rng_state_all()
    return st


def set_rng_state(st: Mapping[str, Any]) -> None:
    """Restore :func:`rng_state`'s output. Generators absent from ``st`` are left as they are (checkpoints of
    older VGGT runs saved only ``torch``); the CUDA states are restored where CUDA is available."""
    if not isinstance(st, Mapping) or "torch" not in st:
        got = sorted(st) if isinstance(st, Mapping) else type(st).__name__
        raise ValueError(f"rng state must be a mapping with at least 'torch' (from rng_state()); got {got}")
    torch.set_rng_state(st["torch"])
    if "numpy" in st:
        np.random.set_state(st["numpy"])
    if "python" in st:
        random.setstate(st["python"])
    if "cuda" in st and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(st["cuda"])


# --------------------------------------------------------------------------------------------------
# EMA


class EMA:
    """Exponential moving average of parameters, diffusers' ``EMAModel`` semantics in plain torch.

    After the ``k``-th :meth:`step` (``s = k - update_after_step - 1``) the decay is 0 for ``s <= 0``, else
    ``1 - (1 + s / inv_gamma) ** -power`` with ``use_ema_warmup`` or ``(1 + s) / (10 + s)`` without, clipped
    to ``[min_decay, decay]``; each shadow moves as ``shadow -= (1 - decay) * (shadow - param)`` (a
    parameter without gradient is copied). The state dict has diffusers' keys (``shadow_params`` a list
    in parameter order), so either class loads the other's and the next update is bit for bit the same.
    Diffusers was kept out so that ``training/`` depends on torch only; the policy runs trained with
    ``EMAModel(decay, use_ema_warmup=True, power)`` resume unchanged.

    Args:
        parameters: the tracked parameters (their order is the state's order).
        decay: the largest decay; min_decay: the smallest once updates begin.
        update_after_step: steps before the average starts (decay 0 until then).
        use_ema_warmup, inv_gamma, power: the warm-up schedule above.
    """

    def __init__(self, parameters: Iterable[Tensor], decay: float = 0.9999, min_decay: float = 0.0,
                 update_after_step: int = 0, use_ema_warmup: bool = False, inv_gamma: float = 1.0,
                 power: float = 2 / 3) -> None:
        if not 0.0 <= float(decay) <= 1.0:
            raise ValueError(f"decay must be in [0, 1]; got {decay}")
        self.shadow_params: list[Tensor] = [p.detach().clone() for p in parameters]
        self.decay, self.min_decay = float(decay), float(min_decay)
        self.update_after_step, self.use_ema_warmup = int(update_after_step), bool(use_ema_warmup)
        self.inv_gamma, self.power = inv_gamma, power
        self.optimization_step = 0
        self.cur_decay_value: float | None = None
        self.temp_stored_params: list[Tensor] | None = None

    def get_decay(self, optimization_step: int) -> float:
        """The decay used by the ``optimization_step``-th update (1-based)."""
        step = max(0, optimization_step - self.update_after_step - 1)
        if step <= 0:
            return 0.0
        if self.use_ema_warmup:
            value = 1 - (1 + step / self.inv_gamma) ** -self.power
        else:
            value = (1 + step) / (10 + step)
        return max(min(value, self.decay), self.min_decay)

    def _check(self, params: list[Tensor], what: str) -> None:
        if len(params) != len(self.shadow_params):
            raise ValueError(f"{what} must be the {len(self.shadow_params)} tracked parameters; got {len(params)}")

    @torch.no_grad()
    def step(self, parameters: Iterable[Tensor]) -> None:
        """One update towards ``parameters`` (the tracked ones, in the same order)."""
        params = list(parameters)
        self._check(params, "parameters")
        self.optimization_step += 1
        decay = self.get_decay(self.optimization_step)
        self.cur_decay_value = decay
        one_minus_decay = 1 - decay
        train = [(s, p) for s, p in zip(self.shadow_params, params) if p.requires_grad]
        for s, p in zip(self.shadow_params, params):
            if not p.requires_grad:
                s.copy_(p)
        if train:  # the same three roundings per element as diffusers' per-tensor loop, in three batched kernels
            shadow = [s for s, _ in train]
            diff = torch._foreach_sub(shadow, [p for _, p in train])
            torch._foreach_mul_(diff, one_minus_decay)
            torch._foreach_sub_(shadow, diff)

    @torch.no_grad()
    def copy_to(self, parameters: Iterable[Tensor]) -> None:
        """Write the averages into ``parameters``."""
        params = list(parameters)
        self._check(params, "parameters")
        for s, p in zip(self.shadow_params, params):
            p.data.copy_(s.to(p.device).data)

    def store(self, parameters: Iterable[Tensor]) -> None:
        """Keep a CPU copy of ``parameters`` (e.g. before :meth:`copy_to` for an evaluation)."""
        self.temp_stored_params = [p.detach().cpu().clone() for p in parameters]

    @torch.no_grad()
    def restore(self, parameters: Iterable[Tensor]) -> None:
        """Put back what :meth:`store` kept."""
        if self.temp_stored_params is None:
            raise RuntimeError("EMA.restore() needs a store() first")
        for c, p in zip(self.temp_stored_params, parameters):
            p.data.copy_(c.data)
        self.temp_stored_params = None

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> EMA:
        """Move the shadows (``dtype`` applies to floating-point ones only)."""
        self.shadow_params = [s.to(device=device, dtype=dtype) if s.is_floating_point() else s.to(device=device)
                              for s in self.shadow_params]
        return self

    def state_dict(self) -> dict[str, Any]:
        """Diffusers' ``EMAModel.state_dict()`` layout (references to the shadows, as torch's modules do)."""
        return {"decay": self.decay, "min_decay": self.min_decay, "optimization_step": self.optimization_step,
                "update_after_step": self.update_after_step, "use_ema_warmup": self.use_ema_warmup,
                "inv_gamma": self.inv_gamma, "power": self.power, "shadow_params": self.shadow_params}

    @torch.no_grad()
    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Load :meth:`state_dict` (or diffusers' ``EMAModel``'s): its schedule settings, step and shadows; the
        shadows are copied into the current ones, so they keep their device and dtype."""
        if not isinstance(state, Mapping) or "shadow_params" not in state:
            got = sorted(state) if isinstance(state, Mapping) else type(state).__name__
            raise ValueError("ema state must be an EMA / diffusers EMAModel state dict with 'shadow_params'; got "
                             f"{got} (an older torch AveragedModel state cannot resume: set ema.enabled=false or retrain)")
        shadow = state["shadow_params"]
        if not isinstance(shadow, (list, tuple)) or len(shadow) != len(self.shadow_params):
            n = len(shadow) if isinstance(shadow, (list, tuple)) else type(shadow).__name__
            raise ValueError(f"ema shadow_params must hold {len(self.shadow_params)} tensors; got {n}")
        bad = [i for i, (s, t) in enumerate(zip(self.shadow_params, shadow)) if tuple(s.shape) != tuple(t.shape)]
        if bad:
            i = bad[0]
            raise ValueError(f"ema shadow_params[{i}] must have shape {tuple(self.shadow_params[i].shape)}; "
                             f"got {tuple(shadow[i].shape)} ({len(bad)} tensors differ)")
        decay = float(state.get("decay", self.decay))
        if not 0.0 <= decay <= 1.0:
            raise ValueError(f"ema decay must be in [0, 1]; got {decay}")
        self.decay = decay
        self.min_decay = float(state.get("min_decay", self.min_decay))
        self.optimization_step = int(state.get("optimization_step", self.optimization_step))
        self.update_after_step = int(state.get("update_after_step", self.update_after_step))
        self.use_ema_warmup = bool(state.get("use_ema_warmup", self.use_ema_warmup))
        self.inv_gamma = state.get("inv_gamma", self.inv_gamma)
        self.power = state.get("power", self.power)
        for s, t in zip(self.shadow_params, shadow):
            s.copy_(t)


# --------------------------------------------------------------------------------------------------
# learning-rate schedule

SCHEDULES = ("cosine", "linear", "constant", "constant_with_warmup")
"""The schedule names :func:`lr_schedule` knows (diffusers' ``get_scheduler`` names, the same values)."""


def lr_lambda(name: str, warmup_steps: int, total_steps: int, floor: float = 0.0,
              first_step_trains: bool = False) -> Callable[[int], float]:
    """The LR factor of scheduler step ``t`` (``LambdaLR``'s multiplier of the base LR).

    Warm-up rises linearly over ``warmup_steps``: ``t / warmup`` (diffusers: factor 0 at the first
    optimizer step) or, with ``first_step_trains``, ``(t + 1) / warmup`` (reaching 1 at ``warmup - 1``).
    Then ``cosine``: ``0.5 (1 + cos(pi p))``, ``p = (t - warmup) / (total - warmup)`` clipped to 1;
    ``linear``: ``1 - p`` (at least 0); ``constant_with_warmup``: 1; ``constant``: 1 without warm-up.
    Every factor ``f`` becomes ``floor + (1 - floor) f`` (``floor`` = the final LR / base LR). With
    ``floor=0`` and ``first_step_trains=False`` these are diffusers' values for every ``t <= total``.
    """
    if name not in SCHEDULES:
        raise ValueError(f"optim.scheduler must be one of {', '.join(SCHEDULES)}; got {name!r}")
    warmup, total, shift = int(warmup_steps), int(total_steps), 1 if first_step_trains else 0
    if warmup < 0 or total < 1:
        raise ValueError(f"warmup_steps must be >= 0 and total_steps >= 1; got {warmup} and {total}")

    def factor(step: int) -> float:
        if name == "constant":
            return 1.0
        if step < warmup:
            return floor + (1 - floor) * float(step + shift) / float(max(1, warmup))
        if name == "constant_with_warmup":
            return 1.0
        progress = float(step - warmup) / float(max(1, total - warmup))
        if name == "linear":  # diffusers' form of 1 - progress (the same rounding)
            return floor + (1 - floor) * max(0.0, float(total - step) / float(max(1, total - warmup)))
        return floor + (1 - floor) * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))

    return factor


def lr_schedule(optimizer: torch.optim.Optimizer, name: str, warmup_steps: int, total_steps: int, floor: float = 0.0,
                first_step_trains: bool = False) -> torch.optim.lr_scheduler.LambdaLR:
    """``LambdaLR`` over :func:`lr_lambda` (a plain function, so its state dict is diffusers' and loads either way)."""
    return torch.optim.lr_scheduler.LambdaLR(optimizer, lr_lambda(name, warmup_steps, total_steps, floor, first_step_trains))


# --------------------------------------------------------------------------------------------------
# checkpoints


def training_state(step: int, epoch: int, batch_in_epoch: int, model: Mapping[str, Tensor],
                   optimizer: torch.optim.Optimizer, scheduler: Any, ema: EMA | None = None,
                   rng: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The exact-resume payload: ``step`` (optimizer steps done), the data position (``epoch``, the next
    ``batch_in_epoch``), the ``model`` state dict, optimizer, scheduler and EMA states (``ema`` None if off)
    and ``rng`` (default: this process's :func:`rng_state`). References, not copies: save it right away."""
    return {"step": int(step), "epoch": int(epoch), "batch_in_epoch": int(batch_in_epoch), "model": model,
            "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
            "ema": ema.state_dict() if ema is not None else None, "rng": dict(rng) if rng is not None else rng_state()}


def save_checkpoint(path: str | Path, fmt: str, state: Mapping[str, Any], **extra: Any) -> Path:
    """Write ``{"format": fmt, **state, **extra}`` atomically (:func:`argus.io.atomic_torch_save`: a crash
    leaves the previous file intact)."""
    path = Path(path)
    atomic_torch_save({"format": fmt, **state, **extra}, path)
    return path


def read_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> Any:
    """``torch.load`` of a checkpoint file; ValueError naming the file when it is missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint must be an existing file; got {str(path)!r}")
    try:
        return torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means "not a checkpoint"
        raise ValueError(f"checkpoint {path} could not be read ({type(e).__name__}: {e})") from None


def load_checkpoint(path: str | Path, fmt: str, kind: str = "a checkpoint of this trainer",
                    map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint and check its ``format``; ValueError naming the file and why it is not ``kind``."""
    return check_format(read_checkpoint(path, map_location), path, fmt, kind)


def check_format(ckpt: Any, path: str | Path, fmt: str, kind: str = "a checkpoint of this trainer") -> dict[str, Any]:
    """``ckpt`` when it is a dict of format ``fmt``; else ValueError naming the file ``path`` and what it holds."""
    if not isinstance(ckpt, dict) or ckpt.get("format") != fmt:
        got = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(f"checkpoint {path} is not {kind} (expected format {fmt!r}; got {got!r})")
    return ckpt


def restore_training_state(ckpt: Mapping[str, Any], optimizer: torch.optim.Optimizer, scheduler: Any,
                           ema: EMA | None = None, rng: Mapping[str, Any] | None = None) -> tuple[int, int, int]:
    """Load a :func:`training_state`'s optimizer, scheduler, EMA (if both sides have one) and RNG (``rng``, default
    ``ckpt["rng"]``; a DDP rank passes its own); returns ``(step, epoch, batch_in_epoch)``. The model's
    weights are the caller's (policies leave frozen parts out; the VGGT trainer loads strictly)."""
    optimizer.load_state_dict(ckpt["optimizer"])
    scheduler.load_state_dict(ckpt["scheduler"])
    if ema is not None and ckpt.get("ema") is not None:
        ema.load_state_dict(ckpt["ema"])
    set_rng_state(ckpt["rng"] if rng is None else rng)
    return int(ckpt["step"]), int(ckpt["epoch"]), int(ckpt["batch_in_epoch"])


# --------------------------------------------------------------------------------------------------
# metrics log


def truncate_jsonl(path: str | Path, step: int) -> None:
    """Keep the lines of a JSON-lines log whose ``step`` is <= ``step`` (those written after the checkpoint a
    run resumes from are replayed); atomic, a no-op if the file does not exist."""
    path = Path(path)
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln).get("step", 0) <= step]
    atomic_write_text("".join(ln + "\n" for ln in keep), path)


class MetricsLog:
    """``metrics.jsonl``: one JSON object per line, appended and flushed as written.

    ``reset(step)`` before the loop: ``None`` (a fresh run) deletes an old file, a step (a resumed run) cuts it
    back to that step. Use as a context manager around the loop, ``write(record)`` inside. ``active=False``
    (DDP ranks other than 0) makes every call a no-op.
    """

    def __init__(self, path: str | Path, active: bool = True) -> None:
        self.path, self.active = Path(path), bool(active)
        self._file = None

    def reset(self, step: int | None) -> None:
        if not self.active:
            return
        if step is None:
            self.path.unlink(missing_ok=True)
        else:
            truncate_jsonl(self.path, step)

    def __enter__(self) -> MetricsLog:
        if self.active:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "a")  # noqa: SIM115 - closed in __exit__
        return self

    def write(self, record: Mapping[str, Any]) -> None:
        if self.active:
            if self._file is None:
                with open(self.path, "a") as f:  # outside a with-block: one line at a time
                    f.write(json.dumps(dict(record)) + "\n")
                return
            self._file.write(json.dumps(dict(record)) + "\n")
            self._file.flush()

    def __exit__(self, *exc: object) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
