"""Demonstrations -> LeRobot v3 datasets (lerobot's own writer), written atomically.

Features: :mod:`argus.schema` (cameras ``cam0``/``cam1``; ``observation.state`` = ee x, y, z, ee yaw,
gripper opening; ``action`` = ee target x, y, z, yaw, gripper close). :func:`load_dataset` opens a dataset
with depth in metres.

Written by the benchmarks' shared writer (:mod:`argus_bench.dataset`): atomically, resumably; every
episode is a pure function of (task, regime, seed, episode index, image size), so a resumed or restarted
run writes the same dataset.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from argus.schema import ACTION, camera_features, vector_features
from argus_bench import dataset as shared
from argus_bench.dataset import (  # noqa: F401  (MARKER, DEPTH_RANGE_M, episode_seed, load_dataset: this module's API)
    DEPTH_RANGE_M,
    MARKER,
    demo_stream,
    episode_seed,
    first_success,
    load_dataset,
    write_dataset,
)
from argus_bench.tabletop.cameras import REGIMES, local_pair, resolve_cameras
from argus_bench.tabletop.env import ACTION_NAMES, CONTROL_HZ, STATE_NAMES, TabletopEnv
from argus_bench.tabletop.scene import CAMERA_NAMES
from argus_bench.tabletop.tasks import TASKS


def dataset_features(image_size: tuple[int, int], video: bool = False) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of a tabletop dataset (:mod:`argus.schema`)."""
    return {**vector_features(STATE_NAMES, ACTION_NAMES), **camera_features(CAMERA_NAMES, image_size, video=video)}


def record_demo(
    env: TabletopEnv, seed: int, cameras: Any, settle_steps: int = 4, repose_every: int = 0,
    repose_pairs: str = "band",
) -> tuple[list[dict[str, np.ndarray]], bool]:
    """Run the expert once; return the frames (observation + action) and whether it succeeded.

    ``repose_every = k > 0`` draws a new camera pair from ``cameras`` (a regime or region name) every
    ``k`` frames, from a stream seeded by ``seed`` (the per-frame calibration records each pair);
    ``repose_pairs="local"`` draws every pair, the first included, with :func:`local_pair` instead.
    """
    obs, info = env.reset(seed=seed, options={"cameras": cameras})
    cam_rng = np.random.default_rng([int(seed), 104729]) if repose_every > 0 else None
    draw = (lambda: local_pair(cam_rng, env.fovy)) if repose_pairs == "local" else (
        lambda: resolve_cameras(cameras, cam_rng, env.fovy))
    if cam_rng is not None and repose_pairs == "local":
        env.set_cameras(draw())
        obs = env.observe()
    expert = env.expert()
    frames: list[dict[str, np.ndarray]] = []
    extra = 0
    while True:
        if expert.done:
            if info["is_success"] or extra >= settle_steps:
                break
            extra += 1
        if cam_rng is not None and frames and len(frames) % repose_every == 0:
            env.set_cameras(draw())
            obs = env.observe()
        action = expert.act()
        frames.append({**obs, ACTION: action})
        obs, _, _, _, info = env.step(action)
    return frames, bool(info["is_success"])


@dataclass
class GenerateConfig(shared.GenerateConfig):
    """The tabletop's generator options (:class:`argus_bench.dataset.GenerateConfig`, and ``repose_every``)."""

    TASKS: ClassVar[tuple[str, ...]] = TASKS
    REGIMES: ClassVar[tuple[str, ...]] = REGIMES
    REPO_PREFIX: ClassVar[str] = "argus/bench_"

    task: str = "pick_place"
    root: str = "data/argus_bench"
    repose_every: int = 0           # k > 0: a new camera pair every k frames (3D-model training data, not policies)
    repose_pairs: str = "band"      # with repose_every: band (the diverse regime's pairs) | local (region-sized pairs)

    def validate(self) -> None:
        super().validate()
        if self.repose_every < 0:
            raise ValueError(f"repose_every must be >= 0 (0: one camera pair per demonstration); got {self.repose_every}")
        if self.repose_every and self.regime == "fixed":
            raise ValueError("repose_every > 0 needs regime=diverse (the fixed regime has one camera pair); got regime='fixed'")
        if self.repose_pairs not in ("band", "local"):
            raise ValueError(f"repose_pairs must be 'band' or 'local'; got {self.repose_pairs!r}")
        if self.repose_pairs == "local" and not self.repose_every:
            raise ValueError("repose_pairs=local needs repose_every > 0 (it draws the re-posed pairs); got repose_every=0")


_WORKER_ENV: dict[tuple, TabletopEnv] = {}


def _demo_job(task: str, image_size: int, regime: str, seed: int, episode: int, max_attempts: int,
              repose_every: int = 0, repose_pairs: str = "band") -> dict[str, Any]:
    """One successful demonstration (retrying new seeds); runs in a worker process or in-process."""
    key = (task, image_size)
    env = _WORKER_ENV.get(key)
    if env is None:
        env = _WORKER_ENV[key] = TabletopEnv(task, image_size=(image_size, image_size), cameras=regime)
    return first_success(lambda s: record_demo(env, s, regime, repose_every=repose_every, repose_pairs=repose_pairs),
                         env, seed, episode, max_attempts)


def generate(cfg: GenerateConfig, on_episode: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Write ``cfg.episodes`` successful expert demonstrations to a LeRobot dataset at ``cfg.root``.

    ``on_episode(i)`` is called after episode ``i`` is saved (progress hooks, interruption tests).
    Returns the generation summary that is also stored in ``meta/argus_bench.json``.
    """
    cfg.validate()
    keys = ("task", "regime", "episodes", "seed", "image_size", "repose_every", "repose_pairs")
    args = [(cfg.task, int(cfg.image_size), cfg.regime, int(cfg.seed), i, cfg.max_attempts, cfg.repose_every,
             cfg.repose_pairs) for i in range(cfg.episodes)]
    h = w = int(cfg.image_size)
    return write_dataset(
        root=cfg.root, repo_id=cfg.resolved_repo_id, fps=CONTROL_HZ,
        features=dataset_features((h, w), video=bool(cfg.video)), robot_type="argus_mocap_gripper",
        demos=lambda start: demo_stream(_demo_job, args[start:], cfg.workers), episodes=cfg.episodes, config=asdict(cfg),
        same_keys={k: getattr(GenerateConfig, k) for k in keys}, overwrite=cfg.overwrite, video=bool(cfg.video),
        image_writer_threads=cfg.image_writer_threads, progress=cfg.progress, desc=f"{cfg.task}/{cfg.regime}",
        on_episode=on_episode,
    )
