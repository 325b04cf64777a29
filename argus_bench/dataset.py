"""The benchmarks' demonstration writer: expert demonstrations -> a LeRobot v3 dataset, atomically.

Shared by :mod:`argus_bench.tabletop.dataset` and :mod:`argus_bench.metaworld.dataset`; a benchmark brings
its features (:mod:`argus.schema`), its control rate and a stream of successful demonstrations.

Writing is atomic and resumes: episodes go to a hidden sibling directory which is renamed to ``root``
only after ``finalize()``, so an interrupted run leaves ``root`` untouched (absent, or the previous
complete dataset). The sibling keeps what was written, with :data:`PROGRESS` (the generation config and
the metadata of every episode handed to the writer); the next run with the same config reopens it
(``LeRobotDataset.resume``) and simulates only the missing episodes. Every demonstration is a pure function
of the generation config and its episode index, so the resumed dataset is the one an uninterrupted run
writes. A leftover that cannot be resumed (another config, or torn by a hard kill) is deleted and the run
restarts. ``meta/argus_bench.json`` (:data:`MARKER`), written last, marks a complete dataset and holds the
generation config and the per-episode seeds and cameras.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from argus.io import atomic_write_text
from argus.schema import DEPTH_INFO, K_INFO, ROBOT_BASE, T_INFO, is_depth_key
from argus_bench.cameras import MIN_IMAGE_PX

MARKER = "meta/argus_bench.json"
"""Written last into a complete dataset: generation config and per-episode seeds/cameras."""

PROGRESS = "meta/argus_bench.progress.json"
"""In an unfinished dataset: the generation config and the metadata of the episodes written so far."""

DEPTH_RANGE_M = (0.05, 6.0)
"""Depth range of the video format's quantiser (m): the benchmarks' cameras see the table and floor at 0.3-3.3 m."""


def episode_seed(seed: int, episode: int, attempt: int) -> int:
    """Seed of one attempt at one demonstration (independent streams per episode and attempt)."""
    return int(np.random.SeedSequence([int(seed), 7919, int(episode), int(attempt)]).generate_state(1)[0])


@dataclasses.dataclass
class GenerateConfig:
    """The options of every benchmark's generator (``python -m argus_bench.generate benchmark=... key=value``).

    A benchmark subclasses it with its defaults (``task``, ``root``, ...), its :attr:`TASKS` / :attr:`REGIMES`,
    its :attr:`REPO_PREFIX` and any options of its own (appended after these).
    """

    TASKS: ClassVar[Sequence[str]] = ()
    REGIMES: ClassVar[Sequence[str]] = ()
    REPO_PREFIX: ClassVar[str] = "argus/bench_"
    """``repo_id`` when none is given: ``<REPO_PREFIX><task>_<regime>``."""

    task: str = ""
    regime: str = "fixed"
    episodes: int = 100
    root: str = ""
    repo_id: str = ""
    seed: int = 0
    image_size: int = 128
    overwrite: bool = False
    max_attempts: int = 5
    workers: int = -1
    image_writer_threads: int = 2
    progress: bool = True
    video: bool = False             # LeRobot's video format: RGB as AV1, depth as lossless 12-bit HEVC (log-quantised)

    def validate(self) -> None:
        if self.task not in self.TASKS:
            raise ValueError(f"task must be one of {list(self.TASKS)}; got {self.task!r}")
        if self.regime not in self.REGIMES:
            raise ValueError(f"regime must be one of {list(self.REGIMES)}; got {self.regime!r}")
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1; got {self.episodes}")
        if not MIN_IMAGE_PX <= self.image_size <= 1024:
            raise ValueError(f"image_size must be in [{MIN_IMAGE_PX}, 1024]; got {self.image_size}")
        if not self.root:
            raise ValueError("root must be a directory path; got ''")
        if self.max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1; got {self.max_attempts}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0 (every demonstration's seed derives from it); got {self.seed}")
        if self.workers < -1:
            raise ValueError(f"workers must be -1 (automatic), 0 (in the writer process) or >= 1; got {self.workers}")
        if self.image_writer_threads < 0:
            raise ValueError(f"image_writer_threads must be >= 0; got {self.image_writer_threads}")

    @property
    def resolved_repo_id(self) -> str:
        return self.repo_id or f"{self.REPO_PREFIX}{self.task}_{self.regime}"


OPTIONS_HELP = {
    "episodes": "number of successful demonstrations",
    "root": "output directory of the LeRobot dataset (written atomically)",
    "seed": "base seed; every demonstration is a pure function of (seed, episode index)",
    "overwrite": "replace an existing dataset at root",
    "workers": "simulation worker processes (-1: cpu_count - 1, at most 4; 0: simulate in the writer process)",
    "image_writer_threads": "threads of lerobot's asynchronous image writer",
    "progress": "show a progress bar",
    "video": "LeRobot's video format (RGB AV1, depth lossless HEVC) instead of PNG frames",
}
"""What the help says of the options every benchmark's :class:`GenerateConfig` has (a benchmark adds its own)."""


def generate_help(usage: str, about: Sequence[str], tasks: Sequence[str], regimes: Sequence[str],
                  config: type[GenerateConfig], descriptions: Mapping[str, str]) -> str:
    """A benchmark's ``python -m argus_bench.generate benchmark=... help`` page: ``usage``, the ``about`` lines,
    the ``tasks`` lines, the regimes and every option of ``config`` (``  key=  description [default: value]``,
    described by ``descriptions``)."""
    d = config()
    options = [f"  {f.name + '=':<22} {descriptions.get(f.name, '')} [default: {getattr(d, f.name)!r}]"
               for f in dataclasses.fields(config)]
    return "\n".join([usage, "", *about, "", "tasks:", *tasks, "", f"regimes: {', '.join(regimes)}", "",
                      "options (key=value):", *options])


def first_success(record: Callable[[int], tuple[list[dict[str, np.ndarray]], bool]], env: Any, seed: int,
                  episode: int, max_attempts: int) -> dict[str, Any]:
    """One successful demonstration for :func:`write_dataset`: ``record(s)`` (frames, success) for the seeds
    :func:`episode_seed` ``(seed, episode, attempt)`` until it succeeds; ``env``'s cameras and instruction
    are those of the successful attempt. RuntimeError after ``max_attempts`` failures."""
    for attempt in range(max_attempts):
        s = episode_seed(seed, episode, attempt)
        frames, ok = record(s)
        if ok:
            return {"episode": episode, "seed": s, "attempt": attempt, "frames": frames,
                    "cameras": [dataclasses.asdict(p) for p in env.camera_poses], "instruction": env.instruction}
    raise RuntimeError(f"the expert failed {max_attempts} times in a row on episode {episode} of {env.task_name}")


def read_marker(root: str | Path) -> dict[str, Any] | None:
    """The generation summary of a complete dataset at ``root`` (None: absent, incomplete or unreadable)."""
    p = Path(root) / MARKER
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def to_lerobot_frame(frame: Mapping[str, np.ndarray], task: str) -> dict[str, Any]:
    """An env frame (observation + action) -> LeRobot's ``add_frame`` dict (depth ``[H, W, 1]``, the task string)."""
    out: dict[str, Any] = {k: (v[..., None] if is_depth_key(k) else v) for k, v in frame.items()}
    out["task"] = task
    return out


def depth_encoder():
    """LeRobot's depth video encoder over :data:`DEPTH_RANGE_M`."""
    from lerobot.configs.video import DepthEncoderConfig

    return DepthEncoderConfig(depth_min=DEPTH_RANGE_M[0], depth_max=DEPTH_RANGE_M[1])


def default_workers() -> int:
    """Simulation worker processes by default: cpu_count - 1, at most 4 (0, in-process, on one core)."""
    n = os.cpu_count() or 1
    return 0 if n < 2 else min(n - 1, 4)


def demo_stream(job: Callable[..., dict[str, Any]], args: Sequence[tuple], workers: int) -> Iterator[dict[str, Any]]:
    """Yield ``job(*a)`` for every ``a`` in ``args``, in order, simulated in ``workers`` processes (0 = here).

    ``job`` must be a module-level function (spawned workers import it). Closing the generator stops the
    workers now.
    """
    workers = default_workers() if workers < 0 else workers
    if workers == 0:
        for a in args:
            yield job(*a)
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
        while nxt < len(args) or pending:
            while nxt < len(args) and len(pending) < 2 * workers + 1:  # bounded look-ahead (memory)
                pending.append(pool.submit(job, *args[nxt]))
                nxt += 1
            yield pending.popleft().result()
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def write_dataset(
    *,
    root: str | Path,
    repo_id: str,
    fps: int,
    features: dict[str, dict[str, Any]],
    robot_type: str,
    demos: Callable[[int], Iterator[dict[str, Any]]],
    episodes: int,
    config: dict[str, Any],
    same_keys: Mapping[str, Any],
    overwrite: bool = False,
    video: bool = False,
    image_writer_threads: int = 2,
    progress: bool = True,
    desc: str = "",
    extra: dict[str, Any] | None = None,
    on_episode: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Write ``episodes`` demonstrations from ``demos`` to a LeRobot dataset at ``root``, atomically.

    ``demos(start)`` yields the demonstrations ``start, start + 1, ..`` (``start`` > 0 when an interrupted
    run is resumed), each a dict with ``episode``, ``seed``, ``attempt`` (failed expert attempts before
    it), ``frames`` (env observations + ``action``), ``cameras`` and ``instruction``. ``config`` (the
    generation config) is stored in the summary; an existing complete dataset whose config matches it on
    ``same_keys`` (key -> default when the stored config lacks it) and on ``video`` is kept as it is unless
    ``overwrite``; an unfinished one that matches on them (``episodes`` aside) is resumed.
    ``extra`` is merged into the summary (``meta/argus_bench.json``), which is returned.
    ``on_episode(i)`` is called after episode ``i`` is saved (progress hooks, interruption tests).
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
    root = Path(root).expanduser().resolve()
    keys = {**dict(same_keys), "video": False}  # the storage format is part of what a dataset is, on every benchmark

    def matches(marker: dict[str, Any] | None) -> bool:
        return marker is not None and all(marker.get("config", {}).get(k, d) == config.get(k) for k, d in keys.items())

    done = read_marker(root)
    if root.exists():
        if matches(done) and not overwrite:
            print(f"{root} already holds this complete dataset; nothing to do (overwrite=true to regenerate)")
            return done  # type: ignore[return-value]
        if not overwrite:
            raise ValueError(
                f"root {root} exists and holds a different or incomplete dataset; pass overwrite=true or another root"
            )
    tmp = root.parent / f".{root.name}.incomplete"
    if not root.exists() and matches(read_marker(tmp)):  # killed between the two renames of an overwrite
        os.replace(tmp, root)
        shutil.rmtree(root.parent / f".{root.name}.old", ignore_errors=True)
        return read_marker(root)  # type: ignore[return-value]
    root.parent.mkdir(parents=True, exist_ok=True)
    encoders = {"depth_encoder": depth_encoder()} if video else {}
    identity = {k: config.get(k) for k in keys if k != "episodes"}
    ds, state = _resume(tmp, repo_id, identity, episodes, image_writer_threads, encoders)
    if ds is None:
        ds = LeRobotDataset.create(repo_id=repo_id, fps=fps, features=features, root=tmp, robot_type=robot_type,
                                   use_videos=bool(video), image_writer_threads=image_writer_threads, **encoders)
    episodes_meta: list[dict[str, Any]] = state["episodes"]
    frames_total = sum(e["length"] for e in episodes_meta)
    failures = sum(e["attempt"] for e in episodes_meta)
    instruction: str = state.get("instruction", "")
    t0 = time.perf_counter() - float(state.get("seconds", 0.0))
    stream = demos(len(episodes_meta))
    try:
        bar = tqdm(total=episodes, initial=len(episodes_meta), desc=desc, unit="demo", disable=not progress)
        for demo in stream:
            instruction = demo["instruction"]
            for fr in demo["frames"]:
                ds.add_frame(to_lerobot_frame(fr, instruction))
            n = len(demo["frames"])
            episodes_meta.append({k: demo[k] for k in ("episode", "seed", "attempt", "cameras")} | {"length": n})
            # recorded before the episode is saved: a resumed run keeps as many entries as the dataset has episodes
            atomic_write_text(json.dumps({"identity": identity, "episodes": episodes_meta, "instruction": instruction,
                                          "seconds": time.perf_counter() - t0}), tmp / PROGRESS)
            ds.save_episode()
            frames_total += n
            failures += demo["attempt"]
            bar.update(1)
            bar.set_postfix(frames=frames_total, expert_failures=failures)
            if on_episode is not None:
                on_episode(demo["episode"])
        bar.close()
        ds.finalize()
    except BaseException:
        if hasattr(stream, "close"):
            stream.close()  # stops the simulation workers now
        try:
            ds.finalize()  # flushes what was saved, so the next run resumes from it
        except Exception:  # noqa: BLE001 - a torn leftover is restarted by the next run
            pass
        raise
    elapsed = time.perf_counter() - t0
    (tmp / PROGRESS).unlink(missing_ok=True)
    summary = {
        "config": config | {"repo_id": repo_id, "root": str(root)},
        "fps": fps,
        "instruction": instruction,
        "frames": frames_total,
        "expert_failures": failures,
        "seconds": elapsed,
        "episodes": episodes_meta,
        "conventions": {"T_world_cam": T_INFO.format(frame=ROBOT_BASE), "K": K_INFO, "depth": DEPTH_INFO},
        **(extra or {}),
    }
    text = json.dumps(summary, indent=1)
    (tmp / MARKER).write_text(text)
    summary = json.loads(text)  # as read back, so a resumed run returns what a fresh one does
    if root.exists():  # overwrite=true: swap in the new copy, then drop the old one
        old = root.parent / f".{root.name}.old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(root, old)
        os.replace(tmp, root)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, root)
    return summary


def _resume(tmp: Path, repo_id: str, identity: Mapping[str, Any], episodes: int, image_writer_threads: int,
            encoders: Mapping[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Reopen the unfinished dataset at ``tmp`` for appending, with its progress record (episodes metadata cut
    to the episodes the dataset holds); ``(None, fresh record)`` after deleting ``tmp`` when it cannot be
    resumed: another generation config, more episodes than asked for, or a leftover a hard kill tore."""
    from lerobot.datasets import LeRobotDataset

    fresh: dict[str, Any] = {"episodes": []}
    if not tmp.exists():
        return None, fresh
    why = "it holds no progress record"
    try:
        state = json.loads((tmp / PROGRESS).read_text()) if (tmp / PROGRESS).is_file() else None
        if state is not None and state.get("identity") != dict(identity):
            why = "it was written with another generation config"
        elif state is not None:
            ds = LeRobotDataset.resume(repo_id, root=tmp, image_writer_threads=image_writer_threads, **encoders)
            k, have = ds.meta.total_episodes, state["episodes"]
            if k <= len(have) and k <= episodes and ds.meta.total_frames == sum(e["length"] for e in have[:k]):
                state["episodes"] = have[:k]
                print(f"resuming the interrupted run in {tmp} after {k} of {episodes} demonstrations")
                return ds, state
            why = (f"it holds {k} demonstrations, more than the {episodes} asked for" if k > episodes else
                   f"its {k} episodes ({ds.meta.total_frames} frames) do not match its progress record")
            ds.finalize()  # stops its writer before the directory goes
    except Exception as e:  # noqa: BLE001 - whatever is torn, the run restarts
        why = f"it cannot be reopened ({type(e).__name__}: {e})"
    print(f"removing the leftover of an interrupted run ({why}): {tmp}")
    shutil.rmtree(tmp)
    return None, fresh


def load_dataset(root: str | Path, repo_id: str | None = None, **kwargs: Any):
    """Open a benchmark dataset offline with depth in metres (``LeRobotDataset(..., depth_output_unit="m")``)."""
    from lerobot.datasets import LeRobotDataset

    root = Path(root)
    if repo_id is None:
        info = read_marker(root)
        repo_id = (info or {}).get("config", {}).get("repo_id") or "argus/bench"
    kwargs.setdefault("depth_output_unit", "m")
    return LeRobotDataset(repo_id, root=root, **kwargs)
