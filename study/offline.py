"""Offline action error of a trained head on dataset frames (training or held-out episodes).

    python -m study offline checkpoint=<run>/checkpoints/last.pt root=<dataset> [frames=256] [batch_size=64] [seed=0]
        [starts=false] [device=cpu] [use_ema=true] [sampler=DDPM|DDIM inference_steps=N]   (3D Diffuser Actor)

For ``frames`` frames drawn evenly from the dataset, the head predicts its action chunk from the
frame's observation history (what ``select_action`` would execute: ``n_action_steps`` actions)
and the chunk is compared with the expert's actions at the same steps:

- ``pos_cm``: mean / median end-effector target error (cm) over the executed steps;
- ``bias_cm``: the mean signed error (predicted - expert) per axis x, y, z: a systematic offset
  (a head that hovers too high) shows here where ``pos_cm`` only says "far";
- ``hold_cm``: the same for "hold still" (the current end-effector position): a floor to beat;
- ``yaw_deg`` (if the action has a yaw), ``grip_wrong``: gripper command on the wrong side of 0.5.

``starts=true`` uses the first frame of every episode instead (what a rollout sees at reset: a
head that fits its data on average can still miss its first chunk). Steps past the episode end
(padding) are left out. Use it on the training dataset (does the head
fit its data?) and on a held-out one written with another ``seed`` (does it generalise?).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from argus.cli import parse_kv, run_tool, to_bool, to_device, to_int
from policies.common import ACTION, STATE

__all__ = ["offline_error", "main"]


def _frames_dataset(policy: nn.Module, root: str | Path):
    import logging

    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)  # torchcodec probe noise
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from runner.frames import InMemoryFrames
    from policies.features import delta_timestamps

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise ValueError(f"root must be a LeRobot dataset directory (with meta/info.json); got {str(root)!r}")
    plain = LeRobotDataset("argus/offline", root=str(root), depth_output_unit="m")
    dts = delta_timestamps(policy.config, policy.preprocess, plain.meta.fps, plain.meta.features)
    missing = [k for k in dts if k not in plain.meta.features]
    if missing:
        raise ValueError(f"dataset {root} lacks {missing}, which this checkpoint's head reads")
    return InMemoryFrames(plain, dts)


def offline_error(policy: nn.Module, root: str | Path, frames: int = 256, batch_size: int = 64,
                  seed: int = 0, starts: bool = False) -> dict[str, Any]:
    """Predicted vs expert action chunks on ``frames`` frames of the dataset at ``root`` (see the module doc)."""
    from policies.features import batch_to_device

    if frames < 1:
        raise ValueError(f"frames must be >= 1; got {frames}")
    ds = _frames_dataset(policy, root)
    dev = next(policy.parameters()).device
    pool = np.unique(np.asarray(ds.start)) if starts else np.arange(len(ds))  # episode starts, or every frame
    idx = pool[np.unique(np.linspace(0, len(pool) - 1, min(frames, len(pool))).round().astype(int))]
    cfg = policy.config
    start, n = cfg.n_obs_steps - 1, cfg.n_action_steps
    gen = torch.Generator().manual_seed(int(seed))
    delta, hold, yaw, grip, valid = [], [], [], [], []
    policy.eval()
    for s in range(0, len(idx), batch_size):
        items = [ds[int(i)] for i in idx[s:s + batch_size]]
        batch = batch_to_device(torch.utils.data.default_collate(items), dev)
        target = batch[ACTION][:, start:start + n]
        pad = batch["action_is_pad"][:, start:start + n]
        obs = {k: v for k, v in batch.items() if k != ACTION and not k.endswith("_is_pad")}
        noise = torch.randn((len(items), *policy.noise_shape), generator=gen).to(dev)
        with torch.no_grad():
            pred = policy.predict_action_chunk(obs, noise=noise)
        now = batch[STATE][:, -1]
        delta.append(pred[..., :3] - target[..., :3])
        hold.append((now[:, None, :3] - target[..., :3]).norm(dim=-1))
        if policy.action_dim == 5:
            d = pred[..., 3] - target[..., 3]
            yaw.append(torch.rad2deg(torch.atan2(torch.sin(d), torch.cos(d))).abs())
        grip.append(((pred[..., -1] > 0.5) != (target[..., -1] > 0.5)).float())
        valid.append(~pad)
    v = torch.cat(valid).flatten().cpu()
    pick = lambda xs: torch.cat(xs).flatten().cpu()[v].numpy()  # noqa: E731
    d = torch.cat(delta).flatten(0, 1).cpu()[v] * 100  # [steps, 3] signed errors, cm
    p, h, g = d.norm(dim=-1).numpy(), pick(hold) * 100, pick(grip)
    bias = d.mean(0)
    out = {"root": str(root), "frames": int(len(idx)), "starts": bool(starts), "steps": int(v.sum()),
           "pos_cm": {"mean": float(p.mean()), "median": float(np.median(p)), "p90": float(np.percentile(p, 90))},
           "bias_cm": [round(float(b), 3) for b in bias],
           "hold_cm": {"mean": float(h.mean()), "median": float(np.median(h))},
           "grip_wrong": float(g.mean())}
    if yaw:
        y = pick(yaw)
        out["yaw_deg"] = {"mean": float(y.mean()), "median": float(np.median(y))}
    return out


ARGS = {"checkpoint": None, "root": None, "frames": "256", "batch_size": "64", "seed": "0", "device": "cpu", "use_ema": "true",
        "starts": "false", "sampler": "", "inference_steps": ""}


def parse_args(argv: Sequence[str]) -> dict[str, Any]:
    """The typed arguments (ValueError naming a bad one); no checkpoint is read."""
    a = parse_kv(argv, ARGS, ("checkpoint", "root"), "python -m study offline checkpoint=PATH root=DATASET")
    return {"checkpoint": a["checkpoint"], "root": a["root"], "frames": to_int("frames", a["frames"], 1),
            "batch_size": to_int("batch_size", a["batch_size"], 1), "seed": to_int("seed", a["seed"]),
            "device": to_device("device", a["device"]), "use_ema": to_bool("use_ema", a["use_ema"]),
            "starts": to_bool("starts", a["starts"]), "sampler": a["sampler"] or None,
            "inference_steps": to_int("inference_steps", a["inference_steps"], 1) if a["inference_steps"] else None}


def main(argv: Sequence[str] | None = None) -> int:
    def body(a: dict[str, Any]) -> None:
        from argus_bench.evaluate import portable_path
        from runner.closed_loop import load_policy, override_sampler

        policy, ckpt = load_policy(a["checkpoint"], a["device"], a["use_ema"])
        sampler = override_sampler(policy, a["sampler"], a["inference_steps"], a["checkpoint"])
        res = offline_error(policy, a["root"], a["frames"], a["batch_size"], a["seed"], a["starts"])
        res["checkpoint"], res["step"] = portable_path(a["checkpoint"]), int(ckpt["step"])  # never an absolute path
        if sampler is not None:
            res["sampler"] = sampler
        print(json.dumps(res, indent=1))

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
