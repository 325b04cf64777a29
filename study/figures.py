"""The protocol at a glance: the five camera regions seen from above and sample views of each.

    python -m study figures [out=docs/bench_regions.png] [task=pick_place] [seed=0]
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from argus.cli import parse_kv, run_tool, to_int
from argus_bench.tabletop.cameras import BAND, FIXED_POSES, REGIONS, CameraPose
from argus_bench.cameras import world_to_pixels
from argus_bench.render import colorize_depth
from argus_bench.tabletop.env import TabletopEnv
from argus_bench.tabletop.scene import WORKSPACE_CENTER

REGION_COLORS = {
    "a": (230, 60, 50),
    "b": (245, 160, 30),
    "c": (60, 170, 80),
    "d": (40, 120, 220),
    "e": (150, 70, 200),
}


def _eye(az: float, el: float, dist: float) -> np.ndarray:
    return np.asarray(CameraPose.from_spherical(az, el, dist).eye)


def top_down(env: TabletopEnv, size: int = 560, samples_per_region: int = 12, seed: int = 0) -> Image.Image:
    """Bird's-eye render of the table with the regions' ellipses, sampled camera pairs and the fixed cameras."""
    centre = np.array([0.42, 0.14, 0.0])
    overhead = CameraPose(eye=(centre[0] - 1e-3, centre[1], 3.2), target=tuple(centre), fovy=34.0)
    env.set_cameras([overhead, overhead])
    rgb, _ = env.renderer.render(env.data, "cam0", depth=False)
    img = Image.fromarray(rgb).resize((size, size), Image.BICUBIC).convert("RGB")
    T = overhead.T_world_cam()
    K = overhead.K(size, size)
    draw = ImageDraw.Draw(img, "RGBA")
    rng = np.random.default_rng(seed)

    # diverse band: its inner and outer azimuth arcs at mid elevation
    el_mid = float(np.mean(BAND.elevation))
    arc = np.linspace(*BAND.azimuth, 90)
    for dist in BAND.distance:
        pts = np.stack([_eye(a, el_mid, dist) for a in arc])
        draw.line([tuple(p) for p in world_to_pixels(pts, T, K)], fill=(255, 255, 255, 150), width=2)
    for name, reg in REGIONS.items():
        col = REGION_COLORS[name]
        ts = np.linspace(0, 2 * np.pi, 60)
        dist = float(np.mean(reg.distance))
        pts = np.stack(
            [
                _eye(reg.azimuth + reg.half_azimuth * np.cos(t), reg.elevation + reg.half_elevation * np.sin(t), dist)
                for t in ts
            ]
        )
        poly = [tuple(p) for p in world_to_pixels(pts, T, K)]
        draw.polygon(poly, fill=(*col, 70), outline=(*col, 255))
        for _ in range(samples_per_region // 2):
            for p in reg.sample_pair(rng):
                u, v = world_to_pixels(np.asarray([p.eye]), T, K)[0]
                draw.ellipse([u - 3, v - 3, u + 3, v + 3], fill=(*col, 255))
        lab = world_to_pixels(_eye(reg.azimuth, reg.elevation, reg.distance[1] + 0.1)[None], T, K)[0]
        draw.text(
            (lab[0] - 6, lab[1] - 6), f"({name})", fill=(255, 255, 255, 255), stroke_width=2, stroke_fill=(0, 0, 0, 255)
        )
    for p in FIXED_POSES:
        u, v = world_to_pixels(np.asarray([p.eye]), T, K)[0]
        draw.rectangle([u - 5, v - 5, u + 5, v + 5], outline=(255, 255, 255, 255), width=2)
    base = world_to_pixels(np.zeros((1, 3)), T, K)[0]
    draw.text(
        (base[0] + 12, base[1] - 6),
        "robot base (world origin)",
        fill=(255, 255, 255, 255),
        stroke_width=2,
        stroke_fill=(0, 0, 0, 255),
    )
    c = world_to_pixels(WORKSPACE_CENTER[None], T, K)[0]
    draw.line([c[0] - 6, c[1], c[0] + 6, c[1]], fill=(255, 255, 255, 255), width=2)
    draw.line([c[0], c[1] - 6, c[0], c[1] + 6], fill=(255, 255, 255, 255), width=2)
    draw.text(
        (8, 8),
        "top view: regions (a)-(e), camera samples (dots),",
        fill=(255, 255, 255, 255),
        stroke_width=2,
        stroke_fill=(0, 0, 0, 255),
    )
    draw.text(
        (8, 22),
        "fixed-regime cameras (squares), diverse band (white arcs)",
        fill=(255, 255, 255, 255),
        stroke_width=2,
        stroke_fill=(0, 0, 0, 255),
    )
    return img


def region_views(env: TabletopEnv, seed: int = 0, object_seed: int = 3) -> Image.Image:
    """One sampled camera pair per region: a 3 x 5 grid (rows cam0 RGB, cam1 RGB, cam0 depth)."""
    h = env.height
    pad = 18
    grid = Image.new("RGB", (5 * h, 3 * h + pad), (255, 255, 255))
    draw = ImageDraw.Draw(grid)
    for j, name in enumerate(REGIONS):
        env.reset(seed=seed, options={"cameras": name, "object_seed": object_seed, "camera_seed": seed * 10 + j})
        depth0 = None
        for i, cam in enumerate(("cam0", "cam1")):
            rgb, depth = env.renderer.render(env.data, cam, depth=True)
            depth0 = depth if depth0 is None else depth0
            grid.paste(Image.fromarray(rgb), (j * h, pad + i * h))
        grid.paste(Image.fromarray(colorize_depth(depth0)), (j * h, pad + 2 * h))
        draw.text((j * h + h // 2 - 8, 3), f"({name})", fill=REGION_COLORS[name])
    return grid


def make_figure(out: str | Path = "docs/bench_regions.png", task: str = "pick_place", seed: int = 0) -> Path:
    env = TabletopEnv(task, image_size=160, cameras="a")
    env.reset(seed=seed, options={"object_seed": 3})
    top = top_down(env, size=560, seed=seed)
    views = region_views(env, seed=seed)
    env.close()
    w = max(top.width, views.width)
    fig = Image.new("RGB", (w, top.height + views.height + 8), (255, 255, 255))
    fig.paste(top, ((w - top.width) // 2, 0))
    fig.paste(views, ((w - views.width) // 2, top.height + 8))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.save(out)
    return out


def parse_args(argv: Sequence[str]) -> dict[str, str | int]:
    """The typed arguments (ValueError naming a bad one); nothing is rendered."""
    from argus_bench.tabletop.tasks import TASKS

    a = parse_kv(argv, {"out": "docs/bench_regions.png", "task": "pick_place", "seed": "0"})
    if a["task"] not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {a['task']!r}")
    return {"out": a["out"], "task": a["task"], "seed": to_int("seed", a["seed"], 0)}


def main(argv: Sequence[str] | None = None) -> int:
    return run_tool(argv, parse_args, lambda a: print(make_figure(a["out"], a["task"], a["seed"])), __doc__)


if __name__ == "__main__":
    sys.exit(main())
