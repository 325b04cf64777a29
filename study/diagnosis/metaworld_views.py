"""Meta-World diagnosis: what each region's cameras show of the task, where DP + ARGUS falls short.

    python -m study mw-views [task=peg-insert-side-v3] [layouts=5] [steps=10,40,70] [size=64] [fill_gaps=false] \\
        [out=results/diagnosis/metaworld/<task>]

For ``layouts`` evaluation layouts, the scripted expert is run ``steps`` actions in with the cameras of the
fixed pair and of each region (a)-(e) (same layout, same actions: the scene is the same, only the cameras
differ). At each step it measures, per camera setting:

- ``iou``: the canonical view's coverage mask (alpha > 0.5, ARGUS with sensor depth, the study's canonical
  camera at ``size`` px) against the fixed pair's for the same state: what a head trained in the fixed regime
  meets;
- ``object_seen`` / ``goal_seen``: the fraction of (layout, step) samples where the task's object / goal point is
  visible (a depth test: the rendered depth at its pixel at most 4 cm nearer than its own) in at least one of the two
  cameras: what the arm, the object or the fixtures hide;
- ``object_canonical``: the same depth test in the canonical view (its camera, its rendered depth): whether the
  object survives the re-rendering, where the canonical camera's own line of sight (the wall, the arm) can hide it;
- ``px_per_cm_canonical`` / ``px_per_cm_inputs``: image pixels per centimetre at the object (``f / z``), in the
  canonical view and in the finer of the two input cameras: how finely each image resolves the object's position (the
  canonical camera frames the task's whole working box, so a larger box leaves the object fewer pixels);
- ``px_per_cm_table_canonical`` / ``px_per_cm_table_inputs``: the same along the table plane's most foreshortened
  direction at the object (:func:`table_pixels_per_cm`; inputs: each direction read in the camera that resolves it
  better): an oblique camera that gives ``f / z`` across its view gives ``sin(elevation)`` of it along its line of
  sight, where a grasp's placement error would hide.

``fill_gaps=true`` renders with the layer's ``fill_gaps`` footprints (:func:`argus.render.grid_footprint`).

Writes ``<out>/summary.json`` and ``<out>/canonical.png`` (rows: layout 0 at each step; columns: fixed, (a)-(e)).

    python -m study mw-views task=<task> cells=<cell.json>[,<cell.json>] [region=fixed] [steps=0,3,...] [radius=5]

With ``cells`` (result files of trained heads on ``task``), one measure is taken per evaluation *episode* instead:
each of ``region``'s episodes in those files is reset to its own layout and cameras (its ``object_seed``, ``camera_seed``)
and the expert is run ``steps`` actions in; beside each episode's successes in the cells it records
``holes_near_object``, the fraction of canonical pixels within ``radius`` px of the object that no point covers
(what the arm's occlusion shadow leaves beside it), per step and averaged. Writes ``<out>/episodes.json``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from argus.cli import parse_kv, run_tool, to_bool, to_float, to_int, to_list
from argus.geometry import invert_rigid, pixel_grid, project_points, transform_points
from argus.io import atomic_write_text

__all__ = ["holes_near", "main", "pixels_per_cm", "table_pixels_per_cm", "visible"]

SETTINGS = ("fixed", "a", "b", "c", "d", "e")
TOLERANCE_M = 0.04
"""Depth-test slack: the task points are object centres, so the surface in front of one is up to its size nearer."""


def _in_camera(points: torch.Tensor, T_world_cam: torch.Tensor) -> torch.Tensor:
    """World ``points [P, 3]`` in each camera's frame, ``[V, P, 3]`` (float64: the depth tests compare millimetres)."""
    return transform_points(invert_rigid(T_world_cam.double()), points.double().expand(len(T_world_cam), -1, -1))


def visible(points: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, T_world_cam: torch.Tensor,
            tol: float = TOLERANCE_M) -> torch.Tensor:
    """Whether world ``points [P, 3]`` are seen by cameras with z-depth maps ``depth [V, H, W]`` (m, 0 = none),
    intrinsics ``K [V, 3, 3]`` and poses ``T_world_cam [V, 4, 4]`` (OpenCV): ``[V, P]`` bool, in front, inside the
    image, and not behind a nearer surface."""
    uv, z = project_points(_in_camera(points, T_world_cam), K.double())
    H, W = depth.shape[-2:]
    inside = (z > 0) & (uv[..., 0] >= 0) & (uv[..., 0] < W) & (uv[..., 1] >= 0) & (uv[..., 1] < H)
    u, v = uv[..., 0].clamp(0, W - 1).long(), uv[..., 1].clamp(0, H - 1).long()
    d = depth.double().flatten(1).gather(1, v * W + u)  # [V, P]: the depth at each point's pixel
    return inside & (d > 0) & (d > z - tol)


def pixels_per_cm(points: torch.Tensor, K: torch.Tensor, T_world_cam: torch.Tensor) -> torch.Tensor:
    """Image pixels per centimetre of a fronto-parallel displacement at world ``points [P, 3]`` for cameras
    ``K [V, 3, 3]``, ``T_world_cam [V, 4, 4]``: ``f / z / 100`` with ``f`` the mean focal length, ``[V, P]``
    (0 behind a camera)."""
    z = _in_camera(points, T_world_cam)[..., 2]
    f = (K[:, 0, 0] + K[:, 1, 1]).double()[:, None] / 2
    return torch.where(z > 0, f / z.clamp(min=1e-9) / 100, torch.zeros_like(z))


def table_pixels_per_cm(points: torch.Tensor, K: torch.Tensor, T_world_cam: torch.Tensor, directions: int = 180) -> torch.Tensor:
    """Image pixels per centimetre of a displacement on the table plane (world x-y) at world ``points [P, 3]``, for
    ``directions`` headings spread over 180 degrees (0 = +x): ``[V, P, A]`` for cameras ``K [V, 3, 3]``,
    ``T_world_cam [V, 4, 4]`` (0 behind a camera). Its minimum over the headings is the resolution along the most
    foreshortened table direction; :func:`pixels_per_cm` is the best one can get (a camera facing the plane)."""
    a = torch.arange(directions, dtype=torch.float64) * (math.pi / directions)
    step = torch.stack([a.cos(), a.sin(), torch.zeros_like(a)], dim=-1) * 1e-3  # 1 mm: first order to ~1e-3 relative
    pts = points.double()[:, None, :]
    pts = torch.cat([pts, pts + step], dim=1)  # [P, 1 + A, 3]: the point, then its displaced copies
    P, n = pts.shape[:2]
    uv, z = project_points(_in_camera(pts.reshape(-1, 3), T_world_cam), K.double())
    uv, z = uv.reshape(-1, P, n, 2), z.reshape(-1, P, n)
    px = (uv[:, :, 1:] - uv[:, :, :1]).norm(dim=-1) * 10  # per 1 mm -> per cm
    return torch.where(z[:, :, :1] > 0, px, torch.zeros_like(px))


def holes_near(mask: torch.Tensor, uv: torch.Tensor, radius: float) -> torch.Tensor:
    """The fraction of the pixels whose centres lie within ``radius`` px of each ``uv [P, 2]`` (pixel coordinates,
    centres at +0.5) that the coverage ``mask [H, W]`` (bool) leaves uncovered: ``[P]`` (0 for a point with no
    pixel in reach)."""
    grid = pixel_grid(*mask.shape, dtype=uv.dtype)  # [H, W, 2] (u, v)
    near = ((grid - uv[:, None, None]) ** 2).sum(-1) <= radius ** 2  # [P, H, W]
    return (near & ~mask).sum((1, 2)) / near.sum((1, 2)).clamp(min=1)


def _object_uv(env, K: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
    """The task object's centre in a camera ``K [3, 3]``, ``T_world_cam [4, 4]``: ``[1, 2]`` pixels."""
    point = torch.from_numpy(np.asarray(env.task.privileged()["objects"][0], dtype=np.float64))[None]
    return project_points(_in_camera(point, T[None])[0], K.double())[0]


def _expert_frames(env, options: dict, steps: list[int]):
    """Reset ``env`` with ``options`` and run its scripted expert; yield ``(k, obs)`` at each expert step ``k`` of
    ``steps`` (the env is at that step while the caller reads it), until the expert is done."""
    obs, _ = env.reset(options=options)
    ex = env.expert()
    for k in range(max(steps) + 1):
        if k in steps:
            yield k, obs
        if ex.done:
            return
        obs, *_ = env.step(ex.act())


@torch.no_grad()
def _episodes(task: str, cells: list[str], region: str, steps: list[int], size: int, radius: float) -> dict:
    """Per evaluation episode of ``region`` in the result files ``cells``: its successes there and the canonical
    view's holes beside the object at each expert step of ``steps`` (see the module docstring)."""
    from argus_bench.metaworld.env import MetaWorldEnv
    from argus_bench.metaworld.figures import canonical_layer, observation_tensors

    episodes: dict[int, dict] = {}
    for c in cells:
        result = json.loads(Path(c).read_text())
        if result.get("task") != task:
            raise ValueError(f"cells must be results on task {task!r}; {c} is on {result.get('task')!r}")
        for e in result["episodes"]:
            if e["region"] == region:
                ep = episodes.setdefault(int(e["k"]), {"k": int(e["k"]), "object_seed": e["object_seed"],
                                                       "camera_seed": e["camera_seed"], "success": []})
                if (ep["object_seed"], ep["camera_seed"]) != (e["object_seed"], e["camera_seed"]):
                    raise ValueError(f"cells must be scored on the same layouts; episode {e['k']} of {c} has other seeds")
                ep["success"].append(bool(e["success"]))
    if not episodes:
        raise ValueError(f"cells hold no episode in region {region!r}: {cells}")
    env, layer = MetaWorldEnv(task, image_size=size), canonical_layer(task, size)
    K_c, T_c = (x[0] for x in layer.canonical.batch(1))
    for ep in episodes.values():
        holes = {}
        options = {"cameras": region, "object_seed": ep["object_seed"], "camera_seed": ep["camera_seed"]}
        for k, obs in _expert_frames(env, options, steps):
            img, K, T, depth = observation_tensors(obs)
            out = layer(img, K, T, depth=depth)
            holes[k] = float(holes_near(out.mask[0, 0] > 0.5, _object_uv(env, K_c, T_c), radius)[0])
        ep["holes_near_object"] = holes
        ep["holes_near_object_mean"] = float(np.mean(list(holes.values())))
    env.close()
    rows = sorted(episodes.values(), key=lambda e: e["k"])
    group = lambda keep: [e["holes_near_object_mean"] for e in rows if keep(e["success"])]  # noqa: E731
    means = {name: (float(np.mean(g)) if g else None, len(g))
             for name, g in (("always_failed", group(lambda s: not any(s))), ("always_succeeded", group(all)))}
    return {"task": task, "cells": cells, "region": region, "steps": steps, "size": size, "radius_px": radius,
            "holes_near_object_mean": {k: {"mean": m, "episodes": n} for k, (m, n) in means.items()}, "episodes": rows}


@torch.no_grad()
def _views(task: str, layouts: int, steps: list[int], size: int, fill_gaps: bool = False) -> tuple[dict, Image.Image]:
    from argus_bench.metaworld.env import MetaWorldEnv
    from argus_bench.metaworld.figures import canonical_layer, observation_tensors

    env, layer = MetaWorldEnv(task, image_size=size), canonical_layer(task, size, fill_gaps=fill_gaps)
    K_c, T_c = layer.canonical.batch(1)  # the canonical camera is fixed: one K and pose for every sample
    fixed_masks: dict[tuple[int, int], torch.Tensor] = {}
    ious: dict[str, list[float]] = {s: [] for s in SETTINGS}
    seen = {s: {"object": [], "goal": [], "canonical": []} for s in SETTINGS}
    scale = {s: {"canonical": [], "inputs": [], "table_canonical": [], "table_inputs": []} for s in SETTINGS}
    pictures: dict[tuple[int, str], np.ndarray] = {}
    for layout in range(layouts):
        for j, setting in enumerate(SETTINGS):
            options = {"cameras": setting, "object_seed": layout, "camera_seed": 1000 + 10 * layout + j}
            for k, obs in _expert_frames(env, options, steps):
                img, K, T, depth = observation_tensors(obs)
                out = layer(img, K, T, depth=depth)
                mask = out.mask[0, 0] > 0.5
                if setting == "fixed":  # first in SETTINGS: the reference of the other settings' IoU
                    fixed_masks[layout, k] = mask
                f = fixed_masks.get((layout, k))
                if f is not None:
                    ious[setting].append(float((mask & f).sum() / (mask | f).sum().clamp(min=1)))
                if layout == 0:
                    pictures[k, setting] = (out.image[0].permute(1, 2, 0).clamp(0, 1).numpy() * 255).astype(np.uint8)
                p = env.task.privileged()
                points = torch.from_numpy(np.stack([p["objects"][0], p["goal"]]))
                object_seen, goal_seen = visible(points, depth[0], K[0], T[0]).any(0).tolist()  # in either camera
                seen[setting]["object"].append(object_seen)
                seen[setting]["goal"].append(goal_seen)
                seen[setting]["canonical"].append(bool(visible(points[:1], out.depth[0], K_c, T_c)[0, 0]))
                scale[setting]["canonical"].append(float(pixels_per_cm(points[:1], K_c, T_c)[0, 0]))
                scale[setting]["inputs"].append(float(pixels_per_cm(points[:1], K[0], T[0]).max()))
                scale[setting]["table_canonical"].append(float(table_pixels_per_cm(points[:1], K_c, T_c).min()))
                scale[setting]["table_inputs"].append(float(table_pixels_per_cm(points[:1], K[0], T[0]).amax(0).min()))
    env.close()
    summary = {"task": task, "layouts": layouts, "steps": steps, "size": size, "fill_gaps": fill_gaps, "per_setting": {}}
    for s in SETTINGS:
        summary["per_setting"][s] = {"iou_with_fixed": float(np.mean(ious[s])) if ious[s] else None,
                                     "object_seen": float(np.mean(seen[s]["object"])), "goal_seen": float(np.mean(seen[s]["goal"])),
                                     "object_canonical": float(np.mean(seen[s]["canonical"])),
                                     "px_per_cm_canonical": float(np.mean(scale[s]["canonical"])),
                                     "px_per_cm_inputs": float(np.mean(scale[s]["inputs"])),
                                     "px_per_cm_table_canonical": float(np.mean(scale[s]["table_canonical"])),
                                     "px_per_cm_table_inputs": float(np.mean(scale[s]["table_inputs"])),
                                     "samples": len(seen[s]["object"])}
    grid = Image.new("RGB", (len(SETTINGS) * size, len(steps) * size), (255, 255, 255))
    for i, k in enumerate(steps):
        for j, s in enumerate(SETTINGS):
            if (k, s) in pictures:
                grid.paste(Image.fromarray(pictures[k, s]), (j * size, i * size))
    return summary, grid


def parse_args(argv: Sequence[str]) -> dict:
    a = parse_kv(argv, {"task": "peg-insert-side-v3", "layouts": "5", "steps": "10,40,70", "size": "64", "fill_gaps": "false",
                        "out": "", "cells": "", "region": "fixed", "radius": "5"})
    from argus_bench.metaworld.tasks import TASKS

    if a["task"] not in TASKS:
        raise ValueError(f"task must be one of {list(TASKS)}; got {a['task']!r}")
    steps = sorted(set(to_list("steps", a["steps"], int)))
    if any(s < 0 for s in steps):
        raise ValueError(f"steps must be expert steps >= 0; got {a['steps']!r}")
    if not steps:
        raise ValueError("steps must list at least one expert step (e.g. 10,40,70); got none")
    cells = to_list("cells", a["cells"])
    missing = [c for c in cells if not Path(c).is_file()]
    if missing:
        raise ValueError(f"cells must be result files (results/metaworld/<task>/<regime>/<method>/seed<S>.json); not found: {missing}")
    if a["region"] not in SETTINGS:
        raise ValueError(f"region must be one of {list(SETTINGS)}; got {a['region']!r}")
    radius = to_float("radius", a["radius"])
    if radius <= 0:
        raise ValueError(f"radius must be > 0 px; got {a['radius']!r}")
    return {"task": a["task"], "layouts": to_int("layouts", a["layouts"], 1), "steps": steps, "size": to_int("size", a["size"], 16),
            "fill_gaps": to_bool("fill_gaps", a["fill_gaps"]), "out": a["out"] or f"results/diagnosis/metaworld/{a['task']}",
            "cells": cells, "region": a["region"], "radius": radius}


def main(argv: Sequence[str] | None = None) -> int:
    def body(a: dict) -> None:
        out = Path(a["out"])
        if a["cells"]:
            summary = _episodes(a["task"], a["cells"], a["region"], a["steps"], a["size"], a["radius"])
            grid, name = None, "episodes.json"
        else:
            summary, grid = _views(a["task"], a["layouts"], a["steps"], a["size"], a["fill_gaps"])
            name = "summary.json"
        out.mkdir(parents=True, exist_ok=True)
        text = json.dumps(summary, indent=1)
        atomic_write_text(text + "\n", out / name)
        if grid is not None:
            grid.resize((grid.width * 2, grid.height * 2), Image.NEAREST).save(out / "canonical.png")
        print(text)

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
