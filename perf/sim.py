"""Speed of the MuJoCo benchmark: renderer FPS, physics rate, demonstrations per minute.

    .venv/bin/python benchmarks/sim.py                          # quick: renderer + 10 demos, no dataset
    .venv/bin/python benchmarks/sim.py write=true episodes=100  # + the 100-demo LeRobot generation

Options (key=value): ``episodes`` (10) demonstrations for the demos/min figures; ``frames`` (200) renders per
renderer measurement; ``write`` (false) also time a full LeRobot dataset generation; ``workers`` (-1: auto)
simulation workers for ``write``; ``json`` also write the results to this file.

Reports wall-clock and CPU time (``process_time``, all threads of this process) so numbers from a
shared machine can be read: wall >> CPU means other processes were competing for the cores.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from argus.cli import parse_typed, run_tool  # noqa: E402
from argus_bench.tabletop.dataset import GenerateConfig, generate, record_demo  # noqa: E402
from argus_bench.tabletop.env import TabletopEnv  # noqa: E402


def _timed(fn, n: int) -> tuple[float, float]:
    fn()  # warm-up
    t, c = time.perf_counter(), time.process_time()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n, (time.process_time() - c) / n


def bench_renderer(size: int, n: int) -> dict[str, float]:
    env = TabletopEnv("pick_place", image_size=size, cameras="c")
    env.reset(seed=0)
    rgb_w, rgb_c = _timed(lambda: env.render_camera("cam0", depth=False), n)
    rgbd_w, rgbd_c = _timed(lambda: env.render_camera("cam0", depth=True), n)
    obs_w, obs_c = _timed(env._obs, n)
    env.close()
    return {
        "image_size": size,
        "rgb_fps": 1 / rgb_w,
        "rgbd_fps": 1 / rgbd_w,
        "rgbd_fps_cpu": 1 / rgbd_c,
        "two_camera_obs_per_s": 1 / obs_w,
        "two_camera_obs_per_s_cpu": 1 / obs_c,
    }


def bench_physics(task: str, n: int) -> dict[str, float]:
    env = TabletopEnv(task, obs_mode="state")
    env.reset(seed=0)
    a = np.array([0.5, 0.0, 0.2, 0.0, 0.0], np.float32)
    w, c = _timed(lambda: env.step(a), n)
    return {
        "task": task,
        "control_steps_per_s": 1 / w,
        "control_steps_per_s_cpu": 1 / c,
        "substeps_per_control_step": env.n_substeps,
    }


def bench_demos(task: str, size: int, n: int) -> dict[str, float]:
    env = TabletopEnv(task, image_size=size, cameras="diverse")
    t, c = time.perf_counter(), time.process_time()
    frames, ok = 0, 0
    for i in range(n):
        fr, s = record_demo(env, 10_000 + i, "diverse")
        frames += len(fr)
        ok += s
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    env.close()
    return {
        "task": task,
        "image_size": size,
        "demos": n,
        "success": ok,
        "frames_per_demo": frames / n,
        "demos_per_min": 60 * n / wall,
        "demos_per_min_cpu": 60 * n / cpu,
    }


def bench_generate(task: str, size: int, n: int, workers: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as d:
        cfg = GenerateConfig(task=task, regime="diverse", episodes=n, root=f"{d}/ds", image_size=size, workers=workers)
        t, c = time.perf_counter(), time.process_time()
        s = generate(cfg)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        size_mb = sum(f.stat().st_size for f in Path(d, "ds").rglob("*") if f.is_file()) / 2**20
    return {
        "task": task,
        "image_size": size,
        "episodes": n,
        "workers": workers,
        "seconds_total": wall,
        "seconds_writing_loop": s["seconds"],
        "writer_process_cpu_s": cpu,
        "demos_per_min": 60 * n / wall,
        "frames": s["frames"],
        "dataset_mb": size_mb,
    }


OPTIONS = {"episodes": 10, "frames": 200, "write": False, "workers": -1, "json": ""}
USAGE = "python benchmarks/sim.py [episodes=10] [frames=200] [write=false] [workers=-1] [json=<file>]"


def parse_args(argv: list[str]) -> SimpleNamespace:
    """``key=value`` arguments -> typed options as attributes (ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, usage=USAGE, minimum={"episodes": 1, "frames": 1})
    return SimpleNamespace(**a)


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def bench(args: SimpleNamespace) -> int:
    """Measure and print the figures (see the module docstring)."""
    res: dict[str, object] = {
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
        "cpus": os.cpu_count(),
        "loadavg_start": os.getloadavg(),
    }
    res["renderer"] = [bench_renderer(s, args.frames) for s in (128, 224)]
    res["physics"] = [bench_physics(t, 100) for t in ("pick_place", "stack")]
    res["demos"] = [bench_demos(t, 128, args.episodes) for t in ("pick_place", "stack")]
    if args.write:
        res["generate"] = bench_generate("pick_place", 128, args.episodes, args.workers)
    res["loadavg_end"] = os.getloadavg()

    for r in res["renderer"]:
        print(
            f"renderer {r['image_size']}px: RGB {r['rgb_fps']:.0f} fps, RGB-D {r['rgbd_fps']:.0f} fps "
            f"(CPU-bound {r['rgbd_fps_cpu']:.0f}), 2-camera RGB-D obs {r['two_camera_obs_per_s']:.0f}/s"
        )
    for r in res["physics"]:
        print(
            f"physics {r['task']}: {r['control_steps_per_s']:.0f} control steps/s (10 Hz, {r['substeps_per_control_step']} substeps)"
        )
    for r in res["demos"]:
        print(
            f"demos {r['task']} 128px (sim + 2 RGB-D cams, no writing): {r['demos_per_min']:.0f}/min "
            f"(CPU-bound {r['demos_per_min_cpu']:.0f}/min), {r['frames_per_demo']:.1f} frames/demo, {r['success']}/{r['demos']} ok"
        )
    if "generate" in res:
        g = res["generate"]
        print(
            f"generate {g['episodes']} demos to LeRobot: {g['seconds_total']:.1f} s total "
            f"({g['demos_per_min']:.0f} demos/min, {g['dataset_mb']:.0f} MB)"
        )
    print(f"load average {res['loadavg_start']} -> {res['loadavg_end']}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
