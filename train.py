"""Train a policy head: ``python train.py policy=dp preprocess=argus [experiment=...] [key=value ...]``.

Configs live in ``configs/`` (Hydra). A small CPU run on the synthetic dataset:

    python train.py experiment=smoke preprocess=argus

Resume a killed run from its last checkpoint (exactly; same seed, same loss curve):

    python train.py <same overrides> hydra.run.dir=<its directory> resume=true

Several GPUs (or CPU processes) with DistributedDataParallel, the same script under torchrun:

    torchrun --standalone --nproc_per_node=4 train.py <overrides>

``batch_size`` is per process (global batch = batch_size x processes); nothing is rescaled for you.
Only rank 0 writes the run directory (Hydra config, train.log, checkpoints, metrics); the other
ranks log warnings to the console and use rank 0's output_dir. Resume with the same process count.
"""

from __future__ import annotations

import logging
import os
import sys

import hydra
import torch
from omegaconf import DictConfig

import runner.schemas  # noqa: F401 - registers the policy config schemas (configs/policy/*.yaml build on them)
from runner.errors import exit_with_error
from runner.train_loop import train

log = logging.getLogger("argus.train")


@hydra.main(version_base="1.3", config_path="configs", config_name="train")
def main(cfg: DictConfig) -> float | None:
    if cfg.get("torch_threads"):
        torch.set_num_threads(int(cfg.torch_threads))
    if cfg.get("final_eval") is not None:  # the results file records what the run was composed from (study.protocol)
        from hydra.core.hydra_config import HydraConfig
        from omegaconf import open_dict

        from runner.provenance import recipe_record

        hc = HydraConfig.get()
        with open_dict(cfg):
            cfg.final_eval.recipe = recipe_record(hc.runtime.choices, list(hc.overrides.task))
    try:
        out = train(cfg)
    except ValueError as e:  # bad input / config: one clear line, no traceback maze
        exit_with_error(log, e)
    log.info("done: %d steps, final loss %.4f, %.1f samples/s, checkpoint %s",
             out["steps"], out["losses"][-1] if out["losses"] else float("nan"), out["samples_per_s"], out["checkpoint"])
    return out["losses"][-1] if out["losses"] else None


def _quiet_other_ranks(argv: list[str]) -> list[str]:
    """Under torchrun, ranks > 0 write nothing: no .hydra/ or train.log, and (unless the run directory
    is given) no timestamped run directory of their own; ``train`` gives them rank 0's output_dir."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1 or int(os.environ.get("RANK", "0")) == 0:
        return argv
    if any(a in ("-m", "--multirun") for a in argv):
        print("error: torchrun with a Hydra multirun (-m) is not supported; launch one torchrun per configuration",
              file=sys.stderr)
        sys.exit(2)
    given = {a.split("=", 1)[0].lstrip("+~") for a in argv[1:] if "=" in a}
    extra = [o for k, o in (("hydra.output_subdir", "hydra.output_subdir=null"),
                            ("hydra/job_logging", "hydra/job_logging=stdout"),
                            ("hydra.run.dir", "hydra.run.dir=.")) if k not in given]
    return argv + extra


if __name__ == "__main__":
    sys.argv = _quiet_other_ranks(sys.argv)
    main()
