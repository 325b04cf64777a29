"""Speed of the MuJoCo benchmark: renderer FPS, physics rate, demonstrations per minute.

    .venv/bin/python benchmarks/sim.py                      # quick: renderer + 10 demos, no dataset
    .venv/bin/python benchmarks/sim.py --write --episodes 100   # + the 100-demo LeRobot generation

Reports wall-clock and CPU time (``process_time``, all threads of this process) so numbers from a
shared machine can be read: wall >> CPU means other processes were competing for the cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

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


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=10, help="demonstrations for the demos/min figures")
    p.add_argument("--frames", type=int, default=200, help="renders per renderer measurement")
    p.add_argument("--write", action="store_true", help="also time a full LeRobot dataset generation")
    p.add_argument("--workers", type=int, default=-1, help="simulation workers for --write (-1 = auto)")
    p.add_argument("--json", type=str, default="", help="write the results to this file too")
    args = p.parse_args()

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
