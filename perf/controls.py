"""Parameters and training speed of the depth-matched control rows beside plain DP and DP + ARGUS, side by side.

Each row trains under the CPU recipe (``experiment=cpu row=<row>``: batch 64, its precomputed canonical views or
clouds, built untimed) in this one process, interleaved over ``rounds``; the figure is the median steps/s of the
timed steps (``warmup`` steps excluded; data loading included), as perf/train.py times them. ``dp3_online``
is dp3 without the precomputed clouds (its lifting and farthest point sampling in every step).

    python perf/controls.py root=DIR [steps=23] [warmup=3] [rounds=1] [threads=1] [out=FILE] [<train.py override> ...]

``root``: a tabletop dataset (``python -m argus_bench.generate task=pick_place regime=fixed episodes=4 root=DIR
image_size=64``); its ``episodes`` / ``image_size`` are passed to the recipe's ``dataset.generate`` from its metadata.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.train import compose, steps_per_second  # noqa: E402

ROWS = {"dp_none": [], "dp_argus": [], "dp_rgbd": [], "dp3": [], "dp3_online": ["precompute_views=false"]}


def main(argv: list[str]) -> int:
    opts = {"steps": 23, "warmup": 3, "rounds": 1, "threads": 1, "root": None, "out": None}
    rest = []
    for a in argv:
        k, _, v = a.partition("=")
        if k in opts and v:
            opts[k] = v if k in ("root", "out") else int(v)
        else:
            rest.append(a)
    if not opts["root"] or not (Path(opts["root"]) / "meta" / "info.json").is_file():
        raise SystemExit(f"error: root must be a tabletop dataset directory (meta/info.json); got {opts['root']!r}")
    torch.set_num_threads(int(opts["threads"]))
    info = json.loads((Path(opts["root"]) / "meta" / "info.json").read_text())
    size = int(info["features"]["observation.images.cam0"]["shape"][0])
    work = Path(tempfile.mkdtemp(prefix="argus_bench_controls_"))
    base = ["experiment=cpu", f"dataset.root={opts['root']}", f"dataset.generate.episodes={info['total_episodes']}",
            f"dataset.generate.image_size={size}", f"steps={opts['steps']}", "progress=false", "save_freq=100000",
            "keep_freq=0", f"torch_threads={opts['threads']}", *rest]
    from runner.build import build

    params = {}
    for name, extra in ROWS.items():
        pol = build(compose(base + [f"row={name.removesuffix('_online')}", *extra, f"output_dir={work / 'p'}"]))["policy"]
        params[name] = sum(p.numel() for p in pol.get_optim_params())
    res: dict[str, list[float]] = {k: [] for k in ROWS}
    for r in range(int(opts["rounds"])):
        for name, extra in ROWS.items():
            cfg = compose(base + [f"row={name.removesuffix('_online')}", *extra, f"output_dir={work / f'{name}_{r}'}"])
            res[name].append(steps_per_second(cfg, int(opts["warmup"])) / int(cfg.batch_size))
    sps = {k: statistics.median(v) for k, v in res.items()}
    print(f"| row | trainable parameters | steps/s (batch 64, {opts['threads']} thread, {size} px) | vs dp_none |")
    print("|---|---:|---:|---:|")
    for k in ROWS:
        print(f"| {k} | {params[k]:,} | {sps[k]:.2f} | {sps[k] / sps['dp_none']:.2f}x |")
    if opts["out"]:
        Path(opts["out"]).write_text(json.dumps({"params": params, "steps_per_s": sps, "image_size": size,
                                                 "threads": opts["threads"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
