"""Demonstrations -> LeRobot v3 datasets (lerobot's own writer), written atomically.

Features: :mod:`argus.schema` (cameras ``cam0``/``cam1``; ``observation.state`` = ee x, y, z, ee yaw,
gripper opening; ``action`` = ee target x, y, z, yaw, gripper close). :func:`load_dataset` opens a dataset
with depth in metres.

Writing is atomic: episodes go to a hidden sibling directory which is renamed to ``root`` only
after ``finalize()``. An interrupted run leaves ``root`` untouched (absent, or the previous
complete dataset); the next run deletes the leftover and restarts cleanly. Every episode is a
pure function of (task, regime, seed, episode index, image size), so a restarted run writes the
same dataset.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from argus.schema import ACTION, DEPTH_INFO, K_INFO, T_INFO, camera_features, is_depth_key, vector_features
from argus_bench.tabletop.cameras import REGIMES, resolve_cameras
from argus_bench.tabletop.env import ACTION_NAMES, CONTROL_HZ, STATE_NAMES, TabletopEnv
from argus_bench.tabletop.scene import CAMERA_NAMES
from argus_bench.tabletop.tasks import TASKS

MARKER = "meta/argus_bench.json"
"""Written last into a complete dataset: generation config and per-episode seeds/cameras."""


def dataset_features(image_size: tuple[int, int], video: bool = False) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of a tabletop dataset (:mod:`argus.schema`)."""
    return {**vector_features(STATE_NAMES, ACTION_NAMES), **camera_features(CAMERA_NAMES, image_size, video=video)}


def episode_seed(seed: int, episode: int, attempt: int) -> int:
    """Seed of one attempt at one demonstration (independent streams per episode and attempt)."""
    return int(np.random.SeedSequence([int(seed), 7919, int(episode), int(attempt)]).generate_state(1)[0])


def record_demo(
    env: TabletopEnv, seed: int, cameras: Any, settle_steps: int = 4, repose_every: int = 0
) -> tuple[list[dict[str, np.ndarray]], bool]:
    """Run the expert once; return the frames (observation + action) and whether it succeeded.

    ``repose_every = k > 0`` draws a new camera pair from ``cameras`` (a regime or region name) every
    ``k`` frames, from a stream seeded by ``seed`` (the per-frame calibration records each pair).
    """
    obs, info = env.reset(seed=seed, options={"cameras": cameras})
    cam_rng = np.random.default_rng([int(seed), 104729]) if repose_every > 0 else None
    expert = env.expert()
    frames: list[dict[str, np.ndarray]] = []
    extra = 0
    while True:
        if expert.done:
            if info["is_success"] or extra >= settle_steps:
                break
            extra += 1
        if cam_rng is not None and frames and len(frames) % repose_every == 0:
            env.set_cameras(resolve_cameras(cameras, cam_rng, env.fovy))
            obs = env.observe()
        action = expert.act()
        frames.append({**obs, ACTION: action})
        obs, _, _, _, info = env.step(action)
    return frames, bool(info["is_success"])


def _to_lerobot_frame(frame: dict[str, np.ndarray], task: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in frame.items():
        out[k] = v[..., None] if is_depth_key(k) else v
    out["task"] = task
    return out


@dataclass
class GenerateConfig:
    task: str = "pick_place"
    regime: str = "fixed"
    episodes: int = 100
    root: str = "data/argus_bench"
    repo_id: str = ""
    seed: int = 0
    image_size: int = 128
    overwrite: bool = False
    max_attempts: int = 5
    workers: int = -1
    image_writer_threads: int = 2
    progress: bool = True
    video: bool = False             # LeRobot's video format: RGB as AV1, depth as lossless 12-bit HEVC (log-quantised)
    repose_every: int = 0           # k > 0: a new camera pair every k frames (3D-model training data, not policies)

    def validate(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"task must be one of {list(TASKS)}; got {self.task!r}")
        if self.regime not in REGIMES:
            raise ValueError(f"regime must be one of {list(REGIMES)}; got {self.regime!r}")
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1; got {self.episodes}")
        if not 16 <= self.image_size <= 1024:
            raise ValueError(f"image_size must be in [16, 1024]; got {self.image_size}")
        if not self.root:
            raise ValueError("root must be a directory path; got ''")
        if self.repose_every < 0:
            raise ValueError(f"repose_every must be >= 0 (0: one camera pair per demonstration); got {self.repose_every}")
        if self.repose_every and self.regime == "fixed":
            raise ValueError("repose_every > 0 needs regime=diverse (the fixed regime has one camera pair); got regime='fixed'")

    @property
    def resolved_repo_id(self) -> str:
        return self.repo_id or f"argus/bench_{self.task}_{self.regime}"


DEPTH_RANGE_M = (0.05, 6.0)
"""Depth range of the video format's quantiser (m): the benchmark's cameras see the table and floor at 0.3-3.3 m."""


def _depth_encoder():
    from lerobot.configs.video import DepthEncoderConfig

    return DepthEncoderConfig(depth_min=DEPTH_RANGE_M[0], depth_max=DEPTH_RANGE_M[1])


def _is_complete(root: Path) -> dict[str, Any] | None:
    p = root / MARKER
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None


_WORKER_ENV: dict[tuple, TabletopEnv] = {}


def _demo_job(task: str, image_size: int, regime: str, seed: int, episode: int, max_attempts: int,
              repose_every: int = 0) -> dict[str, Any]:
    """One successful demonstration (retrying new seeds); runs in a worker process or in-process."""
    key = (task, image_size)
    env = _WORKER_ENV.get(key)
    if env is None:
        env = _WORKER_ENV[key] = TabletopEnv(task, image_size=(image_size, image_size), cameras=regime)
    for attempt in range(max_attempts):
        s = episode_seed(seed, episode, attempt)
        frames, ok = record_demo(env, s, regime, repose_every=repose_every)
        if ok:
            return {
                "episode": episode,
                "seed": s,
                "attempt": attempt,
                "frames": frames,
                "cameras": [asdict(p) for p in env.camera_poses],
                "instruction": env.instruction,
            }
    raise RuntimeError(f"the expert failed {max_attempts} times in a row on episode {episode}")


def _default_workers() -> int:
    n = os.cpu_count() or 1
    return 0 if n < 2 else min(n - 1, 4)


def _demo_stream(cfg: GenerateConfig):
    """Yield demonstrations in episode order; simulated in ``cfg.workers`` processes (0 = here)."""
    args = (cfg.task, int(cfg.image_size), cfg.regime, int(cfg.seed))
    workers = _default_workers() if cfg.workers < 0 else cfg.workers
    if workers == 0:
        for i in range(cfg.episodes):
            yield _demo_job(*args, i, cfg.max_attempts, cfg.repose_every)
        return
    import multiprocessing as mp
    from collections import deque
    from concurrent.futures import ProcessPoolExecutor

    # spawn: fresh interpreters, so no OpenGL/EGL state is inherited through fork. A worker that dies
    # raises BrokenProcessPool here instead of hanging (scripts calling generate() need a __main__ guard).
    pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"))
    pending: deque = deque()
    try:
        nxt = 0
        while nxt < cfg.episodes or pending:
            while nxt < cfg.episodes and len(pending) < 2 * workers + 1:  # bounded look-ahead (memory)
                pending.append(pool.submit(_demo_job, *args, nxt, cfg.max_attempts, cfg.repose_every))
                nxt += 1
            yield pending.popleft().result()
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def generate(cfg: GenerateConfig, on_episode: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Write ``cfg.episodes`` successful expert demonstrations to a LeRobot dataset at ``cfg.root``.

    ``on_episode(i)`` is called after episode ``i`` is saved (progress hooks, interruption tests).
    Returns the generation summary that is also stored in ``meta/argus_bench.json``.
    """
    import logging

    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)  # torchcodec/ffmpeg probe noise
    import datasets
    from lerobot.datasets import LeRobotDataset
    from tqdm import tqdm

    import multiprocessing as mp

    if getattr(mp.current_process(), "_inheriting", False):  # a spawn worker importing an unguarded script
        raise RuntimeError(
            "generate() ran while a worker process was importing the main module: put the calling code under "
            "`if __name__ == '__main__':` (or pass workers=0)"
        )
    datasets.disable_progress_bars()
    cfg.validate()
    root = Path(cfg.root).expanduser().resolve()
    done = _is_complete(root)
    keys = ("task", "regime", "episodes", "seed", "image_size", "repose_every")
    if root.exists():
        same = done is not None and all(done.get("config", {}).get(k, getattr(GenerateConfig, k)) == getattr(cfg, k) for k in keys)
        if same and not cfg.overwrite:
            print(f"{root} already holds this complete dataset; nothing to do (overwrite=true to regenerate)")
            return done  # type: ignore[return-value]
        if not cfg.overwrite:
            raise ValueError(
                f"root {root} exists and holds a different or incomplete dataset; pass overwrite=true or another root"
            )
    tmp = root.parent / f".{root.name}.incomplete"
    if tmp.exists():
        print(f"removing the leftover of an interrupted run: {tmp}")
        shutil.rmtree(tmp)
    root.parent.mkdir(parents=True, exist_ok=True)

    h = w = int(cfg.image_size)
    ds = LeRobotDataset.create(
        repo_id=cfg.resolved_repo_id,
        fps=CONTROL_HZ,
        features=dataset_features((h, w), video=bool(cfg.video)),
        root=tmp,
        robot_type="argus_mocap_gripper",
        use_videos=bool(cfg.video),
        image_writer_threads=cfg.image_writer_threads,
        **({"depth_encoder": _depth_encoder()} if cfg.video else {}),
    )
    t0 = time.perf_counter()
    episodes_meta, failures, frames_total, instruction = [], 0, 0, ""
    stream = _demo_stream(cfg)
    try:
        bar = tqdm(total=cfg.episodes, desc=f"{cfg.task}/{cfg.regime}", unit="demo", disable=not cfg.progress)
        for demo in stream:
            instruction = demo["instruction"]
            for fr in demo["frames"]:
                ds.add_frame(_to_lerobot_frame(fr, instruction))
            ds.save_episode()
            n = len(demo["frames"])
            frames_total += n
            failures += demo["attempt"]
            episodes_meta.append({k: demo[k] for k in ("episode", "seed", "attempt", "cameras")} | {"length": n})
            bar.update(1)
            bar.set_postfix(frames=frames_total, expert_retries=failures)
            if on_episode is not None:
                on_episode(demo["episode"])
        bar.close()
        ds.finalize()
    except BaseException:
        stream.close()  # stops the simulation workers now
        try:
            ds.finalize()
        except Exception:  # noqa: BLE001 - the temp dir is discarded anyway
            pass
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    elapsed = time.perf_counter() - t0
    summary = {
        "config": asdict(cfg) | {"repo_id": cfg.resolved_repo_id, "root": str(root)},
        "fps": CONTROL_HZ,
        "instruction": instruction,
        "frames": frames_total,
        "expert_failures": failures,
        "seconds": elapsed,
        "episodes": episodes_meta,
        "conventions": {"T_world_cam": T_INFO.format(frame="robot base frame"), "K": K_INFO, "depth": DEPTH_INFO},
    }
    (tmp / MARKER).write_text(json.dumps(summary, indent=1))
    if root.exists():  # overwrite=true: swap in the new copy, then drop the old one
        old = root.parent / f".{root.name}.old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(root, old)
        os.replace(tmp, root)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, root)
    return summary


def load_dataset(root: str | Path, repo_id: str | None = None, **kwargs: Any):
    """Open a benchmark dataset offline with depth in metres (``LeRobotDataset(..., depth_output_unit="m")``)."""
    from lerobot.datasets import LeRobotDataset

    root = Path(root)
    if repo_id is None:
        info = _is_complete(root)
        repo_id = (info or {}).get("config", {}).get("repo_id") or "argus/bench"
    kwargs.setdefault("depth_output_unit", "m")
    return LeRobotDataset(repo_id, root=root, **kwargs)
