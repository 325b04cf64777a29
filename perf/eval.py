"""Cost of closed-loop evaluation per environment step: policies against the scripted expert, same loop.

    .venv/bin/python benchmarks/eval.py [envs=50] [steps=40] [size=64] [serial_episodes=2] [threads=N]

The expert's per-step cost is the simulator and renderer alone (its actions are free). Each policy is the
CPU recipe's DP head (experiment=cpu; untrained weights cost what trained ones do) with preprocess=none and
preprocess=argus, evaluated batched (all environments step together, one policy call per step) and
one environment at a time. Prints seconds per environment step and the ratio to the expert, measured in
this run, side by side (target: batched policy <= 3x the expert).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from argus.cli import parse_typed, run_tool  # noqa: E402
from training.configs import config_dir  # noqa: E402

OPTIONS = {"envs": 50, "steps": 40, "size": 64, "serial_episodes": 2, "threads": int}
"""``steps``: control steps per episode (all episodes run to it); ``serial_episodes``: episodes of the one-at-a-time rows."""
USAGE = "python benchmarks/eval.py [envs=50] [steps=40] [size=64] [serial_episodes=2] [threads=N]"


def recipe_policy(preprocess: str, size: int) -> torch.nn.Module:
    """The CPU recipe's head for ``preprocess`` on ``size`` px cameras (random weights, eval mode)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import instantiate

    from runner.build import make_policy

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["experiment=cpu", f"preprocess={preprocess}"], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    pre, pcfg = instantiate(cfg.preprocess), instantiate(cfg.policy)
    return make_policy(pcfg, pre, 5, 5, (size, size)).eval()


def per_step(policy, envs: int, steps: int, size: int, episodes: int | None = None) -> tuple[float, int]:
    from argus_bench.tabletop.env import TabletopEnv
    from argus_bench.evaluate import ExpertPolicy, evaluate_policy

    n = episodes or envs
    per_region = max(1, n // 5)
    regions = ("a", "b", "c", "d", "e")[: min(5, n)]
    pool = [TabletopEnv("pick_place", image_size=size) for _ in range(min(envs, per_region * len(regions)))]
    pol = policy if policy is not None else ExpertPolicy(pool)
    try:
        t = time.perf_counter()
        res = evaluate_policy(pol, "pick_place", regions=regions, episodes_per_region=per_region, max_steps=steps,
                              image_size=size, env=pool, progress=False)
        dt = time.perf_counter() - t
    finally:
        for e in pool:
            e.close()
    return dt / max(res.timing["env_steps"], 1), res.timing["env_steps"]


def parse_args(argv: list[str]) -> dict:
    """``key=value`` arguments -> typed options (ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, usage=USAGE, minimum=dict.fromkeys(("envs", "steps", "size", "serial_episodes", "threads"), 1))
    return a


def bench(a: dict) -> None:
    if a["threads"]:
        torch.set_num_threads(a["threads"])
    envs, steps, size = a["envs"], a["steps"], a["size"]
    print(f"torch threads {torch.get_num_threads()}, {envs} envs x {steps} steps, {size} px cameras")
    # the expert finishes early; policies with untrained weights run every step, so compare per env step
    base, n = per_step(None, envs, steps, size)
    print(f"{'expert (sim + render)':<28} batched  {1000 * base:7.2f} ms/env-step  1.00x  ({n} steps)")
    for name in ("none", "argus"):
        pol = recipe_policy(name, size)
        b, n = per_step(pol, envs, steps, size)
        print(f"{'DP ' + name:<28} batched  {1000 * b:7.2f} ms/env-step  {b / base:5.2f}x  ({n} steps)")
        s, n = per_step(pol, 1, steps, size, episodes=a["serial_episodes"])
        print(f"{'DP ' + name:<28} one env  {1000 * s:7.2f} ms/env-step  {s / base:5.2f}x  ({n} steps)")


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


if __name__ == "__main__":
    sys.exit(main())
