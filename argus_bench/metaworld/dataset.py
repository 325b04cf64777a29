"""Meta-World demonstrations -> LeRobot v3 datasets (the benchmarks' shared writer, :mod:`argus_bench.dataset`).

    python -m argus_bench.generate benchmark=metaworld task=pick-place-v3 regime=fixed episodes=N root=DIR

Features: :mod:`argus.schema` (cameras ``cam0``/``cam1`` with RGB, depth in metres and per-frame K /
T_world_cam; ``observation.state`` = hand x, y, z, gripper opening; ``action`` = hand target x, y, z, grab
effort) at 40 Hz. A demonstration is Meta-World's scripted expert on the seeded layout of
:func:`~argus_bench.dataset.episode_seed` ``(seed, episode, attempt)``; one that fails (or runs past the
task's episode cap) is dropped and counted, and the next attempt draws a new layout and cameras. The
summary (``meta/argus_bench.json``) records the benchmark, the control rate, the render settings and the
task's working box beside the per-episode seeds and cameras.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from argus.schema import ACTION, camera_features, vector_features
from argus_bench import dataset as shared
from argus_bench.dataset import demo_stream, first_success, load_dataset, write_dataset  # noqa: F401 (load_dataset: API)
from argus_bench.metaworld.cameras import REGIMES
from argus_bench.metaworld.env import (
    ACTION_NAMES,
    CAMERA_NAMES,
    CONTROL_HZ,
    SUBSTEPS,
    STATE_NAMES,
    VISUAL,
    MetaWorldEnv,
)
from argus_bench.metaworld.tasks import MAX_EPISODE_STEPS, TASKS, WORKING_BOXES, workspace_box


def dataset_features(image_size: tuple[int, int], video: bool = False) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of a Meta-World dataset (:mod:`argus.schema`)."""
    return {**vector_features(STATE_NAMES, ACTION_NAMES), **camera_features(CAMERA_NAMES, image_size, video=video)}


def record_demo(env: MetaWorldEnv, seed: int, cameras: Any) -> tuple[list[dict[str, np.ndarray]], bool]:
    """Run the expert once from layout/cameras ``seed``; return the frames (observation + action) and success.

    The episode ends at success (the env terminates) or at the env's episode cap.
    """
    obs, info = env.reset(seed=seed, options={"cameras": cameras})
    expert = env.expert()
    frames: list[dict[str, np.ndarray]] = []
    done = bool(info["is_success"])
    while not done:
        action = expert.act()
        frames.append({**obs, ACTION: action})
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return frames, bool(info["is_success"]) and len(frames) > 0


@dataclass
class GenerateConfig(shared.GenerateConfig):
    """Meta-World's generator options (:class:`argus_bench.dataset.GenerateConfig`)."""

    TASKS: ClassVar[tuple[str, ...]] = TASKS
    REGIMES: ClassVar[tuple[str, ...]] = REGIMES
    REPO_PREFIX: ClassVar[str] = "argus/metaworld_"

    task: str = "pick-place-v3"
    root: str = "data/metaworld"
    max_attempts: int = 10


_WORKER_ENV: dict[tuple, MetaWorldEnv] = {}


def _demo_job(task: str, image_size: int, regime: str, seed: int, episode: int, max_attempts: int) -> dict[str, Any]:
    """One successful demonstration (a new layout per failed attempt); runs in a worker process or in-process."""
    key = (task, image_size)
    env = _WORKER_ENV.get(key)
    if env is None:
        env = _WORKER_ENV[key] = MetaWorldEnv(task, image_size=image_size, cameras=regime)
    return first_success(lambda s: record_demo(env, s, regime), env, seed, episode, max_attempts)


def generate(cfg: GenerateConfig, on_episode: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Write ``cfg.episodes`` successful expert demonstrations of a Meta-World task to ``cfg.root``.

    Returns the generation summary (also ``meta/argus_bench.json``); ``expert_failures`` counts the
    dropped demonstrations.
    """
    cfg.validate()
    keys = ("task", "regime", "episodes", "seed", "image_size")
    args = [(cfg.task, int(cfg.image_size), cfg.regime, int(cfg.seed), i, cfg.max_attempts) for i in range(cfg.episodes)]
    size = (int(cfg.image_size), int(cfg.image_size))
    extra = {
        "benchmark": "metaworld",
        "control": {"hz": CONTROL_HZ, "metaworld_steps_per_action": SUBSTEPS,
                    "max_episode_steps": MAX_EPISODE_STEPS[cfg.task], "action": ACTION_NAMES, "state": STATE_NAMES},
        "visual": dict(VISUAL),
        "working_box": WORKING_BOXES[cfg.task],
        "workspace": workspace_box(cfg.task),
    }
    return write_dataset(
        root=cfg.root, repo_id=cfg.resolved_repo_id, fps=CONTROL_HZ, features=dataset_features(size, bool(cfg.video)),
        robot_type="metaworld_sawyer", demos=lambda start: demo_stream(_demo_job, args[start:], cfg.workers), episodes=cfg.episodes,
        config=asdict(cfg) | {"benchmark": "metaworld"}, same_keys={k: getattr(GenerateConfig, k) for k in keys},
        overwrite=cfg.overwrite, video=bool(cfg.video), image_writer_threads=cfg.image_writer_threads,
        progress=cfg.progress, desc=f"{cfg.task}/{cfg.regime}", extra=extra, on_episode=on_episode,
    )


_HELP_OPTIONS = {
    **shared.OPTIONS_HELP,
    "task": "a Meta-World v3 task (see tasks)",
    "regime": "fixed (two fixed cameras in region (a)) or diverse (a new random pair on the band per demo)",
    "repo_id": "dataset repo id stored in the metadata (default argus/metaworld_<task>_<regime>)",
    "image_size": "square image size of both cameras (render at the policy's size: 64 for the CPU recipe)",
    "max_attempts": "expert attempts (new layouts) per demonstration before giving up; failures are counted",
}


def help_text() -> str:
    """``python -m argus_bench.generate benchmark=metaworld help``."""
    from argus_bench.metaworld.tasks import TASK_INSTRUCTIONS

    return shared.generate_help(
        "usage: python -m argus_bench.generate benchmark=metaworld task=<task> regime=<fixed|diverse> episodes=<N> "
        "root=<dir> [key=value ...]",
        ["Writes N Meta-World scripted-expert demonstrations as a LeRobot v3 dataset (cameras cam0/cam1: RGB,",
         f"depth in metres, per-frame calibration; state; action = hand target xyz + grab effort at {CONTROL_HZ} Hz).",
         "Failed demonstrations are dropped and counted."],
        [f"  {t:<20} {TASK_INSTRUCTIONS[t]} (episode cap {MAX_EPISODE_STEPS[t]} steps)" for t in TASKS], REGIMES,
        GenerateConfig, _HELP_OPTIONS,
    )
