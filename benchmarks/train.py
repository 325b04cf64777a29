"""Training throughput of DP: ``preprocess=none``, ``preprocess=argus`` online, and ARGUS from the cache.

All three run in this one process on the same dataset with the same head sizes, interleaved over
``--rounds`` so that machine load affects them alike; the figure is the median samples/s of the
timed steps (the first ``--warmup`` steps of each run are excluded). The cache is built first
(untimed). The issue's requirement: from the cache >= 0.9x plain DP.

    python benchmarks/train.py [--dataset synthetic|bench] [--root DIR] [--steps 30] [--batch-size 16] \\
        [--device cpu|cuda] [--overrides key=value ...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def compose(overrides: list[str]):
    from hydra import compose as _compose
    from hydra import initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        cfg = _compose("train", overrides=overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg


def steps_per_second(cfg, warmup: int) -> float:
    """Median samples/s over steps after ``warmup`` (per-step wall times from a timing hook)."""
    from policies.training import train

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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="synthetic")
    ap.add_argument("--root", default=None, help="dataset root (default: the dataset config's)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--num-workers", type=int, default=0)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    ap.add_argument("--overrides", nargs="*", default=[], help="extra train.py overrides (policy sizes, canonical size, ...)")
    args = ap.parse_args(argv)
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
    from policies.cache import ensure_cache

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
