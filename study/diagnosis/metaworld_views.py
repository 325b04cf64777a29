"""Meta-World diagnosis: what each region's cameras show of the task, where DP + ARGUS falls short.

    python -m study mw-views [task=peg-insert-side-v3] [layouts=5] [steps=10,40,70] [size=64] \\
        [out=results/diagnosis/metaworld/<task>]

For ``layouts`` evaluation layouts, the scripted expert is run ``steps`` actions in with the cameras of the
fixed pair and of each region (a)-(e) (same layout, same actions: the scene is the same, only the cameras
differ). At each step it measures, per camera setting:

- ``iou``: the canonical view's coverage mask (alpha > 0.5, ARGUS with sensor depth, the study's canonical
  camera at ``size`` px) against the fixed pair's for the same state: what a head trained in the fixed regime
  meets;
- ``object_seen`` / ``goal_seen``: the fraction of (layout, step) samples where the task's object / goal point is
  visible (a depth test: the rendered depth at its pixel at most 4 cm nearer than its own) in at least one of the two
  cameras: what the arm, the object or the fixtures hide.

Writes ``<out>/summary.json`` and ``<out>/canonical.png`` (rows: layout 0 at each step; columns: fixed, (a)-(e)).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from argus.cli import parse_kv, run_tool, to_int, to_list
from argus.io import atomic_write_text

__all__ = ["main", "visible"]

SETTINGS = ("fixed", "a", "b", "c", "d", "e")
TOLERANCE_M = 0.04
"""Depth-test slack: the task points are object centres, so the surface in front of one is up to its size nearer."""


def visible(point: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, tol: float = TOLERANCE_M) -> bool:
    """Whether world ``point [3]`` is seen by a camera with z-depth map ``depth [H, W]`` (m), intrinsics ``K [3, 3]``
    and pose ``T_world_cam [4, 4]`` (OpenCV): in front, inside the image, and not behind a nearer surface."""
    pc = (point - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
    if pc[2] <= 0:
        return False
    u, v = (K[:2, :2] @ (pc[:2] / pc[2]) + K[:2, 2]).astype(float)
    H, W = depth.shape
    if not (0 <= u < W and 0 <= v < H):
        return False
    d = float(depth[int(v), int(u)])
    return d > 0 and d > pc[2] - tol


def _views(task: str, layouts: int, steps: list[int], size: int) -> tuple[dict, Image.Image]:
    from argus_bench.metaworld.env import MetaWorldEnv
    from argus_bench.metaworld.figures import canonical_layer, canonical_of, observation_tensors

    env, layer = MetaWorldEnv(task, image_size=size), canonical_layer(task, size)
    cams = ("cam0", "cam1")
    masks: dict[tuple[int, int, str], torch.Tensor] = {}
    seen = {s: {"object": [], "goal": []} for s in SETTINGS}
    pictures: dict[tuple[int, str], np.ndarray] = {}
    for layout in range(layouts):
        for j, setting in enumerate(SETTINGS):
            obs, _ = env.reset(options={"cameras": setting, "object_seed": layout, "camera_seed": 1000 + 10 * layout + j})
            ex = env.expert()
            for k in range(max(steps) + 1):
                if k in steps:
                    _, K, T, _ = observation_tensors(obs)
                    out = canonical_of(layer, obs)
                    masks[layout, k, setting] = out.mask[0, 0] > 0.5
                    if layout == 0:
                        pictures[k, setting] = (out.image[0].permute(1, 2, 0).clamp(0, 1).numpy() * 255).astype(np.uint8)
                    p = env.task.privileged()
                    for what, point in (("object", p["objects"][0]), ("goal", p["goal"])):
                        seen[setting][what].append(any(
                            visible(point, obs[f"observation.depth.{c}"], K[0, i].numpy(), T[0, i].numpy().astype(float))
                            for i, c in enumerate(cams)))
                if ex.done:
                    break
                obs, *_ = env.step(ex.act())
    env.close()
    summary = {"task": task, "layouts": layouts, "steps": steps, "size": size, "per_setting": {}}
    for s in SETTINGS:
        ious = []
        for (layout, k, setting), m in masks.items():
            if setting == s and (layout, k, "fixed") in masks:
                f = masks[layout, k, "fixed"]
                ious.append(float((m & f).sum() / (m | f).sum().clamp(min=1)))
        summary["per_setting"][s] = {"iou_with_fixed": float(np.mean(ious)) if ious else None,
                                     "object_seen": float(np.mean(seen[s]["object"])), "goal_seen": float(np.mean(seen[s]["goal"])),
                                     "samples": len(seen[s]["object"])}
    grid = Image.new("RGB", (len(SETTINGS) * size, len(steps) * size), (255, 255, 255))
    for i, k in enumerate(steps):
        for j, s in enumerate(SETTINGS):
            if (k, s) in pictures:
                grid.paste(Image.fromarray(pictures[k, s]), (j * size, i * size))
    return summary, grid


def parse_args(argv: Sequence[str]) -> dict:
    a = parse_kv(argv, {"task": "peg-insert-side-v3", "layouts": "5", "steps": "10,40,70", "size": "64", "out": ""})
    from argus_bench.metaworld.tasks import TASKS

    if a["task"] not in TASKS:
        raise ValueError(f"task must be one of {list(TASKS)}; got {a['task']!r}")
    steps = sorted(set(to_list("steps", a["steps"], int)))
    if any(s < 0 for s in steps):
        raise ValueError(f"steps must be expert steps >= 0; got {a['steps']!r}")
    if not steps:
        raise ValueError("steps must list at least one expert step (e.g. 10,40,70); got none")
    return {"task": a["task"], "layouts": to_int("layouts", a["layouts"], 1), "steps": steps, "size": to_int("size", a["size"], 16),
            "out": a["out"] or f"results/diagnosis/metaworld/{a['task']}"}


def main(argv: Sequence[str] | None = None) -> int:
    def body(a: dict) -> None:
        summary, grid = _views(a["task"], a["layouts"], a["steps"], a["size"])
        out = Path(a["out"])
        out.mkdir(parents=True, exist_ok=True)
        text = json.dumps(summary, indent=1)
        atomic_write_text(text + "\n", out / "summary.json")
        grid.resize((grid.width * 2, grid.height * 2), Image.NEAREST).save(out / "canonical.png")
        print(text)

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
