"""`make demo`: ARGUS on an analytic tabletop, every reconstruction mode side by side.

Two RGB-D views from cameras 120 degrees apart go through the layer; each case writes one PNG
(input views | canonical render | analytic ground truth | error) and prints PSNR on covered
pixels and the coverage of the canonical pixels whose surface some input view observes.

    python -m argus.demo [out=outputs/demo] [device=auto|cpu|cuda]

Options (key=value): ``out`` the folder for the PNGs and metrics.json; ``device`` where the layer runs
(auto: cuda where present, else cpu).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image, ImageDraw

import argus
from argus.cli import parse_typed, run_tool, to_device
from argus.reconstruction import DepthReconstruction
from argus.synthetic import TabletopScene, canonical_ground_truth, intrinsics_from_fov, orbit_camera, psnr_coverage

VIEW_SIZE = (392, 518)  # H, W: VGGT's input size for 4:3 images
CANON_SIZE = (224, 224)
CANON_EYE, CANON_TARGET = (0.0, -0.9, 0.8), (0.0, 0.0, 0.05)

CASES = {
    "depth_metric": (DepthReconstruction(), "pair"),
    "emulated_vggt_scale0.37": (DepthReconstruction(emulate_model_frame=True, scale=0.37), "pair"),
    "emulated_vggt_noisy_pair": (DepthReconstruction(emulate_model_frame=True, scale=0.37, pose_noise_deg=1.0, pose_noise_m=0.005, seed=0), "pair"),
    "emulated_vggt_noisy_known_poses": (DepthReconstruction(emulate_model_frame=True, scale=0.37, pose_noise_deg=1.0, pose_noise_m=0.005, seed=0), "known_poses"),
}


def make_views(scene: TabletopScene) -> dict[str, torch.Tensor]:
    """Two RGB-D views, azimuth -150 and -30 degrees (either side of -y; 1.34 m baseline), as a batch of one."""
    K = intrinsics_from_fov(55.0, VIEW_SIZE).expand(2, 3, 3).contiguous()
    T = torch.stack([orbit_camera(-150, 45, 1.0), orbit_camera(-30, 40, 1.1)])
    rgb, depth = scene.render(K, T, VIEW_SIZE)
    return dict(images=rgb[None], intrinsics=K[None], extrinsics=T[None], depth=depth[None])


def to_pil(img: torch.Tensor, size: tuple[int, int] | None = None) -> Image.Image:
    arr = (img.clamp(0, 1).permute(1, 2, 0).cpu().numpy() * 255).round().astype(np.uint8)
    im = Image.fromarray(arr)
    return im.resize((size[1], size[0]), Image.BILINEAR) if size else im


def panel(views: torch.Tensor, render: torch.Tensor, gt: torch.Tensor, title: str) -> Image.Image:
    """views ``[V, 3, H, W]``, render and gt ``[3, h, w]`` -> one labelled strip."""
    h = CANON_SIZE[0]
    vw = int(round(VIEW_SIZE[1] * h / VIEW_SIZE[0]))
    err = (render - gt).abs().mean(0, keepdim=True).mul(4).expand(3, -1, -1)
    tiles = [(to_pil(v, (h, vw)), f"input view {i}") for i, v in enumerate(views)]
    tiles += [(to_pil(render), "ARGUS canonical"), (to_pil(gt), "ground truth"), (to_pil(err), "|error| x4")]
    width = sum(t.width for t, _ in tiles) + 8 * (len(tiles) - 1)
    canvas = Image.new("RGB", (width, h + 40), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    x = 0
    for tile, label in tiles:
        canvas.paste(tile, (x, 22))
        draw.text((x + 4, 4), label, fill=(0, 0, 0))
        x += tile.width + 8
    draw.text((4, h + 26), title, fill=(0, 0, 0))
    return canvas


OPTIONS = {"out": "outputs/demo", "device": "auto"}
USAGE = "python -m argus.demo [out=outputs/demo] [device=auto|cpu|cuda]"


def parse_args(argv: list[str]) -> dict[str, object]:
    """``key=value`` arguments -> ``{"out": Path, "device": torch.device}`` (ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, usage=USAGE)
    return {"out": Path(a["out"]), "device": to_device("device", a["device"])}


def demo(out_dir: Path, dev: torch.device) -> dict[str, dict[str, float]]:
    """Run every case of :data:`CASES` on ``dev``; write the PNGs and ``metrics.json`` to ``out_dir``; return the metrics."""
    out_dir.mkdir(parents=True, exist_ok=True)

    scene = TabletopScene()
    views = {k: v.to(dev) for k, v in make_views(scene).items()}
    cam = argus.CanonicalCamera.look_at(CANON_EYE, CANON_TARGET, fov_deg=50.0, image_size=CANON_SIZE).to(dev)
    gt_rgb, observable = canonical_ground_truth(
        scene, cam.K, cam.T_world_cam, CANON_SIZE, views["intrinsics"][0], views["extrinsics"][0], views["depth"][0]
    )
    print(f"views: 2 x {VIEW_SIZE[1]}x{VIEW_SIZE[0]} RGB-D ({2 * VIEW_SIZE[0] * VIEW_SIZE[1]:,} points) -> canonical {CANON_SIZE[1]}x{CANON_SIZE[0]} on {dev}")
    results = {}
    for name, (rec, mode) in CASES.items():
        layer = argus.ARGUS(reconstruction=rec, canonical=cam, align_mode=mode).to(dev)
        layer(**views)  # warm-up
        t0 = time.perf_counter()
        out = layer(**views)
        if dev.type == "cuda":
            torch.cuda.synchronize()
        dt = time.perf_counter() - t0
        psnr, cov = psnr_coverage(out.image[0], out.mask[0], gt_rgb, observable)
        results[name] = dict(psnr_db=round(psnr, 2), coverage=round(cov, 4), scale=round(float(out.cloud.scale[0]), 4), seconds=round(dt, 3))
        title = f"{name} (align={mode}): PSNR {psnr:.2f} dB on covered pixels, coverage {cov:.1%}, scale s={float(out.cloud.scale[0]):.4f}"
        panel(views["images"][0], out.image[0], gt_rgb, title).save(out_dir / f"{name}.png")
        print(f"  {name:34s} align={mode:12s} PSNR {psnr:6.2f} dB  coverage {cov:6.1%}  s={float(out.cloud.scale[0]):.4f}  {dt * 1e3:6.0f} ms")
    (out_dir / "metrics.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {len(CASES)} PNGs and metrics.json to {out_dir}/")
    return results


def main(argv: list[str] | None = None) -> int:
    """``python -m argus.demo key=value ...`` (see the module docstring); exit code 2 on a bad argument."""
    def body(a: dict) -> None:
        demo(a["out"], a["device"])

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
