"""Generate expert demonstrations as a LeRobot v3 dataset.

    python -m argus_bench.generate task=<task> regime=<fixed|diverse> episodes=<N> root=<dir> \\
        [seed=0] [image_size=128] [repo_id=...] [overwrite=false]

Hydra-style ``key=value`` overrides (``+key=value`` and ``--key=value`` are accepted too).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

from argus_bench.tabletop.cameras import REGIMES
from argus_bench.tabletop.dataset import GenerateConfig, generate
from argus_bench.tabletop.tasks import TASK_INSTRUCTIONS, TASKS

_HELP_OPTIONS = {
    "task": f"one of {', '.join(TASKS)}",
    "regime": "fixed (two fixed cameras in region (a)) or diverse (a new random pair on the perimeter band per demo)",
    "episodes": "number of successful demonstrations",
    "root": "output directory of the LeRobot dataset (written atomically)",
    "repo_id": "dataset repo id stored in the metadata (default argus/bench_<task>_<regime>)",
    "seed": "base seed; every demonstration is a pure function of (seed, episode index)",
    "image_size": "square image size of both cameras (128 default, 224 possible)",
    "overwrite": "replace an existing dataset at root",
    "max_attempts": "expert attempts per demonstration before giving up",
    "workers": "simulation worker processes (-1: cpu_count - 1, at most 4; 0: simulate in the writer process)",
    "image_writer_threads": "threads of lerobot's asynchronous image writer",
    "progress": "show a progress bar",
    "video": "LeRobot's video format (RGB AV1, depth lossless HEVC) instead of PNG frames",
    "repose_every": "k > 0: a new camera pair every k frames (diverse regime; 3D-model training data, not policies)",
}


def help_text() -> str:
    d = GenerateConfig()
    lines = [
        "usage: python -m argus_bench.generate task=<task> regime=<fixed|diverse> episodes=<N> root=<dir> [key=value ...]",
        "",
        "Writes N scripted-expert demonstrations of a benchmark task as a LeRobot v3 dataset",
        "(cameras cam0/cam1: RGB, depth, per-frame calibration; state; action; task string).",
        "",
        "tasks:",
        *[f"  {t:<12} {TASK_INSTRUCTIONS[t]}" for t in TASKS],
        "",
        f"regimes: {', '.join(REGIMES)}",
        "",
        "options (key=value):",
    ]
    for f in dataclasses.fields(GenerateConfig):
        lines.append(f"  {f.name + '=':<22} {_HELP_OPTIONS.get(f.name, '')} [default: {getattr(d, f.name)!r}]")
    return "\n".join(lines)


def _convert(name: str, raw: str, default: object) -> object:
    if isinstance(default, bool):
        low = raw.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{name} must be true or false; got {raw!r}")
    if isinstance(default, int):
        try:
            return int(raw)
        except ValueError:
            raise ValueError(f"{name} must be an integer; got {raw!r}") from None
    return raw


def parse_args(argv: Sequence[str]) -> GenerateConfig:
    """``key=value`` overrides -> :class:`GenerateConfig` (``ValueError`` on unknown keys/values)."""
    cfg = GenerateConfig()
    names = {f.name for f in dataclasses.fields(GenerateConfig)}
    for arg in argv:
        a = arg.lstrip("+").removeprefix("--")
        if "=" not in a:
            raise ValueError(f"arguments must be key=value (keys: {', '.join(sorted(names))}); got {arg!r}")
        key, raw = a.split("=", 1)
        if key not in names:
            raise ValueError(f"unknown option {key!r}; expected one of {', '.join(sorted(names))}")
        setattr(cfg, key, _convert(key, raw, getattr(GenerateConfig(), key)))
    cfg.validate()
    return cfg


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help", "help") for a in argv):
        print(help_text())
        return 0
    try:
        cfg = parse_args(argv)
    except ValueError as e:
        print(f"error: {e}\n\n{help_text()}", file=sys.stderr)
        return 2
    summary = generate(cfg)
    print(
        f"wrote {cfg.episodes} demonstrations ({summary['frames']} frames, {summary['expert_failures']} expert "
        f"failures retried) to {summary['config']['root']} in {summary['seconds']:.1f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
