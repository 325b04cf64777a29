"""LeRobot plugin of the ARGUS project: it only registers what lives in the project.

- ``--policy.type=argus_dp`` / ``argus_dda`` (and ``--policy.path=<pretrained_model>``): the project's heads,
  :class:`policies.dp.DiffusionPolicyHead` and :class:`policies.dda.DiffuserActorHead`, with their processors
  (:mod:`policies.lerobot_pipeline`; LeRobot finds them by naming convention from the config classes).
- the processor steps ``argus_calibration``, ``argus_depth_to_metres`` and ``argus_canonical_view`` (the ARGUS view
  for LeRobot's other policies), and the calibration-keeping converter for pipelines LeRobot reloads.
- ``--env.type=argus_bench``: the benchmark's tasks for ``lerobot-eval`` (:mod:`lerobot_policy_argus.env_argus_bench`).

LeRobot's scripts import this package (distribution name ``lerobot_policy_*``). Under ``lerobot-train`` it also checks
``--dataset.root`` first: a folder that is not a LeRobot dataset ends the run with one line naming it and the command
that writes one, where LeRobot would try the hub (a long network traceback on a machine without it).
"""

import sys
from pathlib import Path

from lerobot_policy_argus.env_argus_bench import ArgusBenchEnvConfig  # registers --env.type=argus_bench
from policies.dda.configuration_dda import DDAConfig  # registers --policy.type=argus_dda
from policies.dp.configuration_dp import DPConfig  # registers --policy.type=argus_dp
from policies.lerobot_pipeline import ArgusCanonicalViewStep, CalibrationStep, DepthToMetresStep, use_calibration_converter

use_calibration_converter()

TRAIN_SCRIPTS = ("lerobot-train", "lerobot_train", "lerobot_train.py")


def check_dataset_root(argv: list[str]) -> str | None:
    """The error for ``lerobot-train --dataset.root=<dir>`` when ``<dir>`` holds no LeRobot dataset, else None."""
    if not argv or Path(argv[0]).name not in TRAIN_SCRIPTS:
        return None
    roots = [a.split("=", 1)[1] for a in argv[1:] if a.startswith("--dataset.root=")]
    if not roots or (Path(roots[-1]) / "meta" / "info.json").is_file():
        return None
    return (f"--dataset.root must be a LeRobot dataset; got {roots[-1]!r} (no meta/info.json). Write one with: "
            f"python -m argus_bench.generate task=pick_place regime=fixed episodes=100 root={roots[-1]}")


if (_error := check_dataset_root(sys.argv)) is not None:
    print(f"error: {_error}", file=sys.stderr)
    raise SystemExit(2)

__all__ = ["ArgusBenchEnvConfig", "ArgusCanonicalViewStep", "CalibrationStep", "DDAConfig", "DPConfig", "DepthToMetresStep",
           "check_dataset_root"]
