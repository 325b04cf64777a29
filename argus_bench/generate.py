"""Generate expert demonstrations as a LeRobot v3 dataset.

    python -m argus_bench.generate [benchmark=tabletop] task=<task> regime=<fixed|diverse> episodes=<N> root=<dir> \\
        [seed=0] [image_size=128] [repo_id=...] [overwrite=false]

``key=value`` arguments (``+key=value`` and ``--key=value`` are accepted too, as Hydra writes them);
``benchmark=`` picks the benchmark's generator from :data:`BENCHMARKS` (``tabletop``, the default, or
``metaworld``), whose typed config (:class:`~argus_bench.tabletop.dataset.GenerateConfig`,
:class:`~argus_bench.metaworld.dataset.GenerateConfig`) takes the rest.
A bad argument exits with code 2 and one ``error:`` line; ``help`` prints the options.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Sequence
from typing import Any

from argus.cli import convert, run, wants_help
from argus_bench.dataset import OPTIONS_HELP, generate_help
from argus_bench.tabletop.cameras import REGIMES
from argus_bench.tabletop.dataset import GenerateConfig, generate
from argus_bench.tabletop.tasks import TASK_INSTRUCTIONS, TASKS


@dataclasses.dataclass(frozen=True)
class Benchmark:
    """A benchmark's demonstration generator: its typed config (a dataclass with ``validate()``), the function
    that writes the dataset from it (returns a summary dict) and its help text."""

    config: type
    generate: Callable[[Any], dict[str, Any]]
    help: Callable[[], str]


def _tabletop() -> Benchmark:
    return Benchmark(GenerateConfig, generate, help_text)


def _metaworld() -> Benchmark:
    from argus_bench.metaworld import dataset as mw

    return Benchmark(mw.GenerateConfig, mw.generate, mw.help_text)


BENCHMARKS: dict[str, Callable[[], Benchmark]] = {"tabletop": _tabletop, "metaworld": _metaworld}
"""``benchmark=`` name -> its generator (a factory, so a benchmark's simulator is imported only when chosen)."""

_HELP_OPTIONS = {
    **OPTIONS_HELP,
    "task": f"one of {', '.join(TASKS)}",
    "regime": "fixed (two fixed cameras in region (a)) or diverse (a new random pair on the perimeter band per demo)",
    "repo_id": "dataset repo id stored in the metadata (default argus/bench_<task>_<regime>)",
    "image_size": "square image size of both cameras (128 default, 224 possible)",
    "max_attempts": "expert attempts per demonstration before giving up",
    "repose_every": "k > 0: a new camera pair every k frames (diverse regime; 3D-model training data, not policies)",
    "repose_pairs": "with repose_every: band (pairs anywhere on the band) or local (region-sized pairs: the "
                    "evaluation's baselines, anywhere on the band)",
}


def help_text() -> str:
    return generate_help(
        "usage: python -m argus_bench.generate [benchmark=tabletop] task=<task> regime=<fixed|diverse> episodes=<N> "
        "root=<dir> [key=value ...]",
        ["Writes N scripted-expert demonstrations of a benchmark task as a LeRobot v3 dataset",
         "(cameras cam0/cam1: RGB, depth, per-frame calibration; state; action; task string).",
         "",
         f"benchmarks: {', '.join(BENCHMARKS)} (benchmark=..., default tabletop)"],
        [f"  {t:<12} {TASK_INSTRUCTIONS[t]}" for t in TASKS], REGIMES, GenerateConfig, _HELP_OPTIONS,
    )


def _normalise(argv: Sequence[str]) -> list[str]:
    return [a.lstrip("+").removeprefix("--") for a in argv]


def select(argv: Sequence[str]) -> tuple[Benchmark, list[str]]:
    """The benchmark ``benchmark=<name>`` names (default ``tabletop``) and the other arguments (normalised)."""
    name, rest = "tabletop", []
    for a in _normalise(argv):
        if a.startswith("benchmark="):
            name = a.partition("=")[2]
        else:
            rest.append(a)
    if name not in BENCHMARKS:
        raise ValueError(f"benchmark must be one of {', '.join(BENCHMARKS)}; got {name!r}")
    return BENCHMARKS[name](), rest


def parse_config(bench: Benchmark, argv: Sequence[str]) -> Any:
    """``key=value`` overrides -> ``bench``'s typed config, validated (ValueError on unknown keys / bad values)."""
    cfg, defaults = bench.config(), bench.config()
    fields = {f.name for f in dataclasses.fields(bench.config)}
    names = ", ".join(sorted(fields | {"benchmark"}))
    for arg in _normalise(argv):
        key, sep, raw = arg.partition("=")
        if not sep:
            raise ValueError(f"arguments must be key=value (keys: {names}); got {arg!r}")
        if key not in fields:
            raise ValueError(f"unknown option {key!r}; expected one of {names}")
        setattr(cfg, key, convert(key, raw, getattr(defaults, key)))
    cfg.validate()
    return cfg


def parse_args(argv: Sequence[str]) -> GenerateConfig:
    """``key=value`` overrides (``benchmark=`` among them) -> the benchmark's config (``ValueError`` on unknown
    keys/values)."""
    bench, rest = select(argv)
    return parse_config(bench, rest)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if wants_help(argv):
        try:
            print(select(argv)[0].help())
        except ValueError:  # an unknown benchmark= asks for help too: the overview
            print(help_text())
        return 0

    def body() -> None:
        bench, rest = select(argv)
        cfg = parse_config(bench, rest)
        summary = bench.generate(cfg)
        print(
            f"wrote {cfg.episodes} demonstrations ({summary['frames']} frames, {summary['expert_failures']} expert "
            f"failures retried) to {summary['config']['root']} in {summary['seconds']:.1f} s"
        )

    return run(body)


if __name__ == "__main__":
    sys.exit(main())
