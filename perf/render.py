"""Splatting speed beside a hard z-buffer, and the ARGUS layer's time per stage.

Workload (issue 2): 406,112 points (two 518x392 RGB-D views of the analytic tabletop) rendered
into 224x224. Every figure is a median over repeated runs measured side by side in this one
process, and ratios are printed, so the machine's load affects both sides alike.

    python benchmarks/render.py [repeat=15] [device=cpu|cuda]   # default: cpu, and cuda too where present
"""

from __future__ import annotations

import statistics
import sys
import time

import torch
from torch.profiler import ProfilerActivity, profile

import argus
from argus.cli import parse_typed, run_tool, to_device, to_int
from argus.demo import CANON_EYE, CANON_SIZE, CANON_TARGET, make_views
from argus.reconstruction import DepthReconstruction
from argus.render import hard_zbuffer, splat
from argus.synthetic import TabletopScene


def timed(fn, repeat: int, device: torch.device) -> float:
    """Median wall time (s) of ``fn()``."""
    ts = []
    for _ in range(repeat):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def interleaved(fns: dict, repeat: int, device: torch.device) -> dict[str, float]:
    """Run the candidates in turn, ``repeat`` rounds, so load spikes hit all of them."""
    for f in fns.values():
        f()  # warm-up
    samples: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, f in fns.items():
            samples[k].append(timed(f, 1, device))
    return {k: statistics.median(v) for k, v in samples.items()}


def pytorch3d_points(points, colors, cam, device):
    """pytorch3d's points renderer on the same cloud, if pytorch3d is installed (optional)."""
    try:
        from pytorch3d.renderer import AlphaCompositor, PerspectiveCameras, PointsRasterizationSettings, PointsRasterizer, PointsRenderer
        from pytorch3d.structures import Pointclouds
    except ImportError:
        return None
    K, T = cam.batch(1)
    # pytorch3d's screen-space cameras are +x left, +y up: flip x and y of OpenCV's camera frame.
    flip = torch.diag(torch.tensor([-1.0, -1.0, 1.0], device=device))
    T_cw = torch.linalg.inv(T)
    R = (flip @ T_cw[0, :3, :3]).T[None]
    tvec = (flip @ T_cw[0, :3, 3])[None]
    h, w = cam.image_size
    cams = PerspectiveCameras(focal_length=K[:, [0, 1], [0, 1]], principal_point=K[:, :2, 2], R=R, T=tvec,
                              in_ndc=False, image_size=((h, w),), device=device)
    raster = PointsRasterizer(cameras=cams, raster_settings=PointsRasterizationSettings(image_size=(h, w), radius=0.75 * 2 / h, points_per_pixel=8))
    renderer = PointsRenderer(rasterizer=raster, compositor=AlphaCompositor())
    cloud = Pointclouds(points=[points[0]], features=[colors[0]])
    return lambda: renderer(cloud)


OPTIONS = {"repeat": 15, "device": str}
USAGE = "python benchmarks/render.py [repeat=15] [device=cpu|cuda]"


def parse_args(argv: list[str]) -> dict:
    """``key=value`` arguments -> ``{"repeat": int, "devices": [torch.device, ...]}`` (ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, usage=USAGE)
    devices = [to_device("device", a["device"])] if a["device"] else \
        [torch.device("cpu")] + ([torch.device("cuda")] if torch.cuda.is_available() else [])
    return {"repeat": to_int("repeat", a["repeat"], minimum=1), "devices": devices}


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def bench(args: dict) -> None:
    """Time the renderers and the layer's stages on each of ``args["devices"]``, ``args["repeat"]`` runs each."""
    devices, repeat = args["devices"], args["repeat"]
    print(f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads")

    views_cpu = make_views(TabletopScene())
    for dev in devices:
        views = {k: v.to(dev) for k, v in views_cpu.items()}
        cam = argus.CanonicalCamera.look_at(CANON_EYE, CANON_TARGET, fov_deg=50.0, image_size=CANON_SIZE).to(dev)
        rec = DepthReconstruction()(views["images"], views["intrinsics"], views["extrinsics"], views["depth"])
        B, V, h, w, _ = rec.points.shape
        points, colors = rec.points.reshape(1, -1, 3), rec.colors.reshape(1, -1, 3)
        valid = rec.valid.reshape(1, -1)
        K, T = cam.batch(1)
        print(f"\n[{dev}] {points.shape[1]:,} points ({V} views of {w}x{h}; {int(valid.sum()):,} valid) -> {CANON_SIZE[1]}x{CANON_SIZE[0]}")
        fns = {
            "hard z-buffer (1 px, scatter-min)": lambda: hard_zbuffer(points, K, T, CANON_SIZE, valid=valid),
            "splat, default footprint": lambda: splat(points, colors, K, T, CANON_SIZE, valid=valid),
            "splat, default footprint, fwd+bwd": lambda: _fwd_bwd(points, colors, K, T, valid),
            # fill_gaps: footprints grown to meet their source-image neighbours (up to 2 px): the cost of the option.
            "splat, grid footprints (<= 2 px)": lambda: splat(points, colors, K, T, CANON_SIZE, valid=valid, grid=(V, h, w),
                                                               max_radius=2.0),
        }
        p3d = pytorch3d_points(points[valid].view(1, -1, 3), colors[valid].view(1, -1, 3), cam, dev)
        if p3d is not None:
            fns["pytorch3d PointsRenderer (8 pts/px)"] = p3d
        res = interleaved(fns, repeat, dev)
        base = res["hard z-buffer (1 px, scatter-min)"]
        for k, t in res.items():
            print(f"  {k:40s} {t * 1e3:9.1f} ms   {t / base:6.2f}x hard z-buffer")
        if p3d is None:
            print("  pytorch3d: not installed (optional; `pip install pytorch3d` to print it beside)")

        # The layer end to end, with the time per stage from its record_function labels.
        layer = argus.ARGUS(DepthReconstruction(), cam).to(dev)
        total = timed(lambda: layer(**views), 1, dev)  # warm-up
        total = timed(lambda: layer(**views), repeat, dev)
        acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if dev.type == "cuda" else [])
        with profile(activities=acts) as prof:
            for _ in range(3):
                layer(**views)
        # On CUDA kernels run asynchronously: attribute their device time to the stage that launched them.
        stage_time = (lambda e: e.device_time_total) if dev.type == "cuda" else (lambda e: e.cpu_time_total)
        stages = {e.key: stage_time(e) / 3 / 1e6 for e in prof.key_averages() if e.key.startswith("argus.")}
        print(f"  ARGUS(DepthReconstruction) end to end: {total * 1e3:.1f} ms per call (median of {repeat})")
        s = sum(stages.values())
        for k in ("argus.validate", "argus.reconstruct", "argus.align", "argus.render"):
            if k in stages:
                print(f"    {k[6:]:12s} {stages[k] / s:6.1%}")


def _fwd_bwd(points, colors, K, T, valid):
    c = colors.detach().requires_grad_()
    p = points.detach().requires_grad_()
    img, alpha, _ = splat(p, c, K, T, CANON_SIZE, valid=valid)
    (img.sum() + alpha.sum()).backward()


if __name__ == "__main__":
    sys.exit(main())
