"""Named preprocessing presets: ``"argus"``, ``"none"``, ``"kyc dataset.canonical.image_size=[32,32]"`` composed from the
repository's Hydra configs (``configs/train.yaml`` with ``dataset=tabletop preprocess=<name>``), for LeRobot's command
line (``--policy.preprocess=argus``). A trained head never needs them: its ``config.json`` holds the composed node.

The configs are found by :func:`training.configs.config_dir` (``$ARGUS_CONFIG_DIR``, else the checkout, else ``./configs``).
"""

from __future__ import annotations

from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from training.configs import config_dir

__all__ = ["DEFAULT_PRESET", "compose_preset"]

DEFAULT_PRESET = "argus"
"""The preprocessing of a config that names none: ``configs/preprocess/argus.yaml`` composed for ``dataset=tabletop``."""


def compose_preset(spec: str | None) -> dict[str, Any]:
    """The preprocessing node of a preset ``"<name> [hydra overrides ...]"`` (None: :data:`DEFAULT_PRESET`)."""
    if spec is not None and not (isinstance(spec, str) and spec.split()):
        raise ValueError(f"policy.preprocess must be a Hydra node (dict), a preset name (e.g. 'argus') or None; got {spec!r}")
    words = (spec or DEFAULT_PRESET).split()
    if GlobalHydra.instance().is_initialized():
        raise ValueError(f"policy.preprocess={spec!r} names a preset, which cannot be composed inside a running Hydra app; "
                         "pass the composed node (OmegaConf.to_container(cfg.preprocess, resolve=True))")
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["dataset=tabletop", f"preprocess={words[0]}", *words[1:]])
    return OmegaConf.to_container(cfg.preprocess, resolve=True)  # type: ignore[return-value]
