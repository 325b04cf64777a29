"""Evaluate a checkpoint in the benchmark: ``python eval.py checkpoint=<run>/checkpoints/last.pt``
(or the scripted expert through the same loop: ``python eval.py expert=true env.task=pick_place``).

Runs the five camera regions x ``env.episodes_per_region`` object configurations and writes
``results.json``, ``results.md`` (successes out of K per region, mean +- s.e.) and videos to the
run directory (``outputs/eval/<time>`` unless ``hydra.run.dir=...``).
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig, OmegaConf

from runner.checkpoint import atomic_write_text
from runner.closed_loop import evaluate_checkpoint
from runner.errors import exit_with_error

log = logging.getLogger("argus.eval")


@hydra.main(version_base="1.3", config_path="configs", config_name="eval")
def main(cfg: DictConfig) -> float:
    try:
        res = evaluate_checkpoint(OmegaConf.to_container(cfg, resolve=True))
    except ValueError as e:
        exit_with_error(log, e)
    print(res.to_markdown())
    t = res.timing
    if t:
        print(f"{t['env_steps']} env steps in {t['seconds']:.1f} s = {t['env_steps_per_s']:.1f} steps/s with {t['num_envs']} envs "
              f"(policy {t['policy_s']:.1f} s, simulation + rendering {t['sim_s']:.1f} s)")
    if cfg.get("results_file"):  # results accumulate in the repository (results/...), tables are made from them
        log.info("results also written to %s", atomic_write_text(res.to_json(), str(cfg.results_file)))
    log.info("results in %s", cfg.out_dir)
    return float(res.mean())


if __name__ == "__main__":
    main()
