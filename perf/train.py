"""Training throughput of DP: ``preprocess=none``, ``preprocess=argus`` online, and ARGUS from the cache.

All three run in this one process on the same dataset with the same head sizes, interleaved over
``rounds`` so that machine load affects them alike; the figure is the median samples/s of the
timed steps (the first ``warmup`` steps of each run are excluded). The cache is built first
(untimed). The issue's requirement: from the cache >= 0.9x plain DP.

    python benchmarks/train.py [dataset=synthetic|bench] [root=DIR] [steps=30] [warmup=5] [rounds=2] \\
        [batch_size=16] [num_workers=0] [device=auto|cpu|cuda] [threads=N] [out=results.json] [<train.py override> ...]

Every other argument is passed to each run as a ``train.py`` override (policy sizes, canonical size, ...),
e.g. ``policy.down_dims=[32,64]``; one that ``train.py`` would refuse is refused here, before any work.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from argus.cli import parse_typed, run_tool  # noqa: E402
from training.configs import config_dir  # noqa: E402

OPTIONS = {"dataset": "synthetic", "root": str, "steps": 30, "warmup": 5, "rounds": 2, "batch_size": 16,
           "num_workers": 0, "device": "auto", "threads": int, "out": str}
USAGE = ("python benchmarks/train.py [dataset=synthetic|bench] [root=DIR] [steps=30] [warmup=5] [rounds=2] "
         "[batch_size=16] [num_workers=0] [device=auto] [threads=N] [out=FILE] [<train.py override> ...]")


def compose(overrides: list[str]):
    from hydra import compose as _compose
    from hydra import initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    import runner.schemas  # noqa: F401 - registers the heads' config schemas that configs/policy/*.yaml extend

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = _compose("train", overrides=overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg


def steps_per_second(cfg, warmup: int) -> float:
    """Median samples/s over steps after ``warmup`` (per-step wall times from a timing hook)."""
    from runner.train_loop import train

    times: list[float] = []
    orig = torch.optim.AdamW.step

    def timed_step(self, *a, **k):
        times.append(time.perf_counter())
        return orig(self, *a, **k)

    torch.optim.AdamW.step = timed_step
    try:
        train(cfg)
    finally:
        torch.optim.AdamW.step = orig
    dts = [b - a for a, b in zip(times[warmup:], times[warmup + 1:])]
    return int(cfg.batch_size) / statistics.median(dts)


def parse_args(argv: list[str]) -> SimpleNamespace:
    """This script's own ``key=value`` options (typed) plus ``overrides``: every other argument, for ``train.py``,
    checked by composing its config once (ValueError, one line, on one Hydra refuses)."""
    own = [a for a in argv if a.partition("=")[0] in OPTIONS and "=" in a]
    overrides = [a for a in argv if a not in own]
    args = parse_typed(own, OPTIONS, usage=USAGE, minimum={"steps": 1, "rounds": 1, "batch_size": 1})
    if not 0 <= args["warmup"] < args["steps"]:
        raise ValueError(f"warmup must be in [0, steps={args['steps']}); got {args['warmup']}")
    if overrides:
        from hydra.errors import HydraException
        from omegaconf.errors import OmegaConfBaseException

        try:
            compose(["experiment=smoke", f"dataset={args['dataset']}", *overrides, "output_dir=/tmp/unused"])
        except (HydraException, OmegaConfBaseException) as e:
            first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), type(e).__name__)
            raise ValueError(f"bad train.py override among {overrides}: {first}") from None
    return SimpleNamespace(**args, overrides=overrides)


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def bench(args: SimpleNamespace) -> int:
    """Build the cache, then time the three runs (see the module docstring); prints the table."""
    if args.threads:
        torch.set_num_threads(args.threads)
    work = Path(tempfile.mkdtemp(prefix="argus_bench_train_"))
    base = ["experiment=smoke", f"dataset={args.dataset}", f"steps={args.steps}", f"batch_size={args.batch_size}",
            f"num_workers={args.num_workers}", f"device={args.device}", "progress=false", "save_freq=100000",
            f"paths.cache_dir={work / 'cache'}", *([f"dataset.root={args.root}"] if args.root else []), *args.overrides]
    runs = {
        "none": base + ["preprocess=none"],
        "argus_online": base + ["preprocess=argus"],
        "argus_cache": base + ["preprocess=argus", "cache.enabled=true"],
    }
    from runner.view_cache import ensure_cache

    t = time.perf_counter()
    ensure_cache(compose(runs["argus_cache"] + [f"output_dir={work / 'prep'}"]))
    build_s = time.perf_counter() - t
    res: dict[str, list[float]] = {k: [] for k in runs}
    for r in range(args.rounds):
        for name, ovr in runs.items():
            res[name].append(steps_per_second(compose(ovr + [f"output_dir={work / f'{name}_{r}'}"]), args.warmup))
    sps = {k: statistics.median(v) for k, v in res.items()}
    out = {
        "device": str(torch.device("cuda" if args.device in ("auto", "cuda") and torch.cuda.is_available() else "cpu")),
        "threads": torch.get_num_threads(), "batch_size": args.batch_size, "dataset": args.dataset,
        "samples_per_s": sps, "ratio_cache_vs_none": sps["argus_cache"] / sps["none"],
        "ratio_online_vs_none": sps["argus_online"] / sps["none"], "cache_build_s": build_s,
    }
    print("| run | samples/s | vs none |\n|---|---:|---:|")
    for k, v in sps.items():
        print(f"| {k} | {v:.1f} | {v / sps['none']:.2f}x |")
    print(f"cache build (untimed above): {build_s:.1f} s; from the cache >= 0.9x plain DP: "
          f"{'yes' if out['ratio_cache_vs_none'] >= 0.9 else 'NO'}")
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
