"""Pictures of the Meta-World benchmark for ``docs/metaworld.md``: the regions from above, sample views per
region, and the canonical (ARGUS) view each region's cameras give.

    python -m argus_bench.metaworld.figures [out=docs] [task=pick-place-v3] [size=128] [seed=0]

Writes ``<out>/metaworld_regions.png`` (top: the table from above with the regions' sampled cameras, the
fixed pair and the robot; bottom: one camera pair per region, rows cam0, cam1, cam0 depth) and
``<out>/metaworld_canonical.png`` (rows: tasks; columns: regions (a)-(e); each the canonical view of
ARGUS with sensor depth, fitted to the task's working box from azimuth 18, elevation 55 degrees, the
``canonical=fit`` camera of ``configs/dataset/metaworld.yaml``).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from argus.cli import parse_kv, run_tool, to_int
from argus_bench.metaworld.cameras import BAND, FIXED_SPHERICAL, REGIONS, CameraPose, pose_at, sample_pair
from argus_bench.metaworld.env import MetaWorldEnv
from argus_bench.metaworld.tasks import TASKS, WORKING_BOXES, workspace_box
from argus_bench.cameras import world_to_pixels
from argus_bench.render import colorize_depth

REGION_COLORS = {"a": (230, 60, 50), "b": (245, 160, 30), "c": (60, 170, 80), "d": (40, 120, 220), "e": (150, 70, 200)}
CANONICAL_DIRECTION = (18.0, 55.0)
"""configs/dataset/metaworld.yaml ``canonical.direction``."""


def top_down(env: MetaWorldEnv, size: int = 480, samples: int = 12, seed: int = 0) -> Image.Image:
    """The table from above (robot at the bottom) with each region's sampled camera centres, the fixed pair
    (squares), the diverse band's arcs (white), the working box (dashed) and the look-at point (cross)."""
    c = env.look_at
    mid = (float(c[0]) + 0.15, float(c[1]) - 0.05)  # between the robot, the table and the regions
    overhead = CameraPose(eye=(mid[0], mid[1] - 0.1, 3.4), target=(mid[0], mid[1], 0.0), fovy=42.0)
    env.set_cameras([overhead, overhead])
    rgb, _ = env.render_camera("cam0", depth=False)
    img = Image.fromarray(rgb).resize((size, size), Image.BICUBIC)
    T, K = overhead.T_world_cam(), overhead.K(size, size)
    draw = ImageDraw.Draw(img, "RGBA")
    el = float(np.mean(BAND.elevation))
    for dist in BAND.distance:
        arc = np.stack([pose_at((a, el, dist), c, unit=env.view_unit).eye for a in np.linspace(*BAND.azimuth, 90)])
        draw.line([tuple(p) for p in world_to_pixels(arc, T, K)], fill=(255, 255, 255, 170), width=2)
    rng = np.random.default_rng(seed)
    for name, region in REGIONS.items():
        col = REGION_COLORS[name]
        for _ in range(samples):
            for p in sample_pair(name, rng, c, env.view_unit):
                u, v = world_to_pixels(np.asarray([p.eye]), T, K)[0]
                draw.ellipse((u - 4, v - 4, u + 4, v + 4), fill=(*col, 230), outline=(0, 0, 0, 160))
        u, v = world_to_pixels(np.asarray([pose_at((region.azimuth, region.elevation, 1.38), c, unit=env.view_unit).eye]), T, K)[0]
        draw.text((u - 8, v - 6), f"({name})", fill=(*col, 255))
    for s in FIXED_SPHERICAL:
        u, v = world_to_pixels(np.asarray([pose_at(s, c, unit=env.view_unit).eye]), T, K)[0]
        draw.rectangle((u - 6, v - 6, u + 6, v + 6), outline=(0, 0, 0, 255), width=2)
    lo, hi = (np.asarray(b, float) for b in WORKING_BOXES[env.task_name])
    box = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0], [lo[0], lo[1], 0]])
    draw.line([tuple(p) for p in world_to_pixels(box, T, K)], fill=(255, 255, 255, 220), width=1)
    u, v = world_to_pixels(np.asarray([c]), T, K)[0]
    draw.line((u - 6, v, u + 6, v), fill=(255, 255, 255, 255), width=2)
    draw.line((u, v - 6, u, v + 6), fill=(255, 255, 255, 255), width=2)
    u, v = world_to_pixels(np.zeros((1, 3)), T, K)[0]
    draw.text((u - 14, min(v, size - 14)), "robot", fill=(255, 255, 255, 255))
    return img


def region_views(env: MetaWorldEnv, seed: int = 0, layout: int = 3, steps: int = 10) -> Image.Image:
    """One camera pair per region on one layout, ``steps`` expert actions in: rows cam0, cam1, cam0 depth."""
    h, pad = env.height, 18
    grid = Image.new("RGB", (5 * h, 3 * h + pad), (255, 255, 255))
    draw = ImageDraw.Draw(grid)
    for j, name in enumerate(REGIONS):
        obs, _ = env.reset(options={"cameras": name, "object_seed": layout, "camera_seed": seed * 10 + j})
        ex = env.expert()
        for _ in range(steps):
            obs, *_ = env.step(ex.act())
        for i, cam in enumerate(("cam0", "cam1")):
            grid.paste(Image.fromarray(obs[f"observation.images.{cam}"]), (j * h, pad + i * h))
        grid.paste(Image.fromarray(colorize_depth(obs["observation.depth.cam0"])), (j * h, pad + 2 * h))
        draw.text((j * h + h // 2 - 8, 3), f"({name})", fill=REGION_COLORS[name])
    return grid


def canonical_layer(task: str, image_size: int = 96, fill_gaps: bool = False):
    """ARGUS with sensor depth and the ``canonical=fit`` camera of ``configs/dataset/metaworld.yaml`` for ``task``
    (``fill_gaps``: the layer's option of that name, footprints up to 2 px as in ``configs/row/dp_argus_fill.yaml``)."""
    from argus import ARGUS, CanonicalCamera
    from argus.reconstruction import DepthReconstruction

    cam = CanonicalCamera.fit(WORKING_BOXES[task], CANONICAL_DIRECTION, (image_size, image_size), fov_deg=45.0, margin=0.03)
    return ARGUS(DepthReconstruction(), cam, align_mode="pair", workspace=workspace_box(task), radius_world=0.012,
                 fill_gaps=fill_gaps, max_radius=2.0 if fill_gaps else 4.0)


def observation_tensors(obs: dict, cams: Sequence[str] = ("cam0", "cam1")) -> tuple[torch.Tensor, ...]:
    """One env observation -> ``images [1, V, H, W, 3]`` uint8, ``K [1, V, 3, 3]``, ``T_world_cam [1, V, 4, 4]`` and
    ``depth [1, V, H, W]``: the layer's inputs."""
    def stack(key: str, shape: tuple[int, ...] | None = None) -> torch.Tensor:
        t = torch.stack([torch.from_numpy(obs[key.format(c)]) for c in cams])
        return (t.reshape(len(cams), *shape) if shape else t)[None]

    return (stack("observation.images.{}"), stack("camera.{}.K", (3, 3)), stack("camera.{}.T_world_cam", (4, 4)),
            stack("observation.depth.{}"))


@torch.no_grad()
def canonical_of(layer, obs: dict):
    """The ARGUS output (sensor depth) of one env observation's two cameras."""
    img, K, T, depth = observation_tensors(obs)
    return layer(img, K, T, depth=depth)


def canonical_views(tasks: Sequence[str], size: int = 128, seed: int = 0, layout: int = 3, steps: int = 10,
                    canonical_size: int = 96) -> Image.Image:
    """Rows: tasks; columns: regions (a)-(e): the canonical view of each region's camera pair (same layout, same step)."""
    pad = 18
    grid = Image.new("RGB", (5 * canonical_size + 150, len(tasks) * canonical_size + pad), (255, 255, 255))
    draw = ImageDraw.Draw(grid)
    for j, name in enumerate(REGIONS):
        draw.text((150 + j * canonical_size + canonical_size // 2 - 8, 3), f"({name})", fill=REGION_COLORS[name])
    for i, task in enumerate(tasks):
        env, layer = MetaWorldEnv(task, image_size=size), canonical_layer(task, canonical_size)
        draw.text((4, pad + i * canonical_size + canonical_size // 2 - 6), task, fill=(0, 0, 0))
        for j, name in enumerate(REGIONS):
            obs, _ = env.reset(options={"cameras": name, "object_seed": layout, "camera_seed": seed * 10 + j})
            ex = env.expert()
            for _ in range(steps):
                obs, *_ = env.step(ex.act())
            out = canonical_of(layer, obs)
            view = (out.image[0].permute(1, 2, 0).clamp(0, 1).numpy() * 255).astype(np.uint8)
            grid.paste(Image.fromarray(view), (150 + j * canonical_size, pad + i * canonical_size))
        env.close()
    return grid


FIGURE_TASKS = ("pick-place-v3", "peg-insert-side-v3", "shelf-place-v3", "pick-place-wall-v3", "push-v3")
"""The rows of ``metaworld_canonical.png``: the tasks with a study row (``study.paths.STUDY_TASKS``, tested equal)."""


def make_figures(out: str | Path = "docs", task: str = "pick-place-v3", size: int = 128, seed: int = 0) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env = MetaWorldEnv(task, image_size=size)
    env.reset(options={"object_seed": 3, "camera_seed": 0})
    top, views = top_down(env, seed=seed), region_views(env, seed=seed)
    env.close()
    w = max(top.width, views.width)
    fig = Image.new("RGB", (w, top.height + views.height + 8), (255, 255, 255))
    fig.paste(top, ((w - top.width) // 2, 0))
    fig.paste(views, ((w - views.width) // 2, top.height + 8))
    paths = [out / "metaworld_regions.png", out / "metaworld_canonical.png"]
    fig.quantize(256, method=Image.Quantize.FASTOCTREE).save(paths[0], optimize=True)  # a palette keeps each PNG under 200 KB
    canonical_views(FIGURE_TASKS, size=size, seed=seed).quantize(256, method=Image.Quantize.FASTOCTREE).save(
        paths[1], optimize=True)
    return paths


def parse_args(argv: Sequence[str]) -> dict[str, str | int]:
    """The typed arguments (ValueError naming a bad one); nothing is rendered."""
    a = parse_kv(argv, {"out": "docs", "task": "pick-place-v3", "size": "128", "seed": "0"})
    if a["task"] not in TASKS:
        raise ValueError(f"task must be one of {list(TASKS)}; got {a['task']!r}")
    return {"out": a["out"], "task": a["task"], "size": to_int("size", a["size"], 32), "seed": to_int("seed", a["seed"], 0)}


def main(argv: Sequence[str] | None = None) -> int:
    return run_tool(argv, parse_args, lambda a: print(*make_figures(a["out"], a["task"], a["size"], a["seed"]), sep="\n"),
                    __doc__)


if __name__ == "__main__":
    sys.exit(main())
