"""``ArgusDiffusionPolicy``: LeRobot's DiffusionPolicy behind the ARGUS layer (frozen, inside the policy)."""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.utils.constants import OBS_IMAGES
from torch import Tensor

from lerobot_policy_argus.canonical import CANONICAL_KEY, ArgusViewSettings, CanonicalRenderer
from lerobot_policy_argus.configuration_argus_diffusion import ArgusDiffusionConfig


class ArgusDiffusionPolicy(DiffusionPolicy):
    """Diffusion Policy whose one image is the ARGUS canonical view of the configured cameras.

    The raw ``observation.images.<cam>`` (and ``observation.depth.<cam>`` for sensor depth) with the
    batch's ``camera.<cam>.K`` / ``T_world_cam`` (or the config's ``calibration_file``) are re-rendered
    into ``observation.images.canonical`` before LeRobot's DiffusionPolicy sees the batch. The layer is
    frozen and not saved (rebuilt from the config).
    """

    config_class = ArgusDiffusionConfig
    name = "argus_diffusion"

    def __init__(self, config: ArgusDiffusionConfig, **kwargs) -> None:
        super().__init__(config, **kwargs)
        self.renderer = CanonicalRenderer(ArgusViewSettings.of(config))

    def get_optim_params(self) -> dict:
        return self.diffusion.parameters()

    def with_canonical(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The batch with ``observation.images.canonical`` ``[B, (T,) 3, h, w]`` rendered by the layer."""
        return self.renderer(batch)

    def forward(self, batch: dict[str, Tensor]):
        return super().forward(self.with_canonical(batch))

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        return super().select_action(self.with_canonical(batch), noise=noise)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        if CANONICAL_KEY not in batch and OBS_IMAGES not in batch:  # raw observations (not select_action's queue)
            batch = self.with_canonical(batch)
        return super().predict_action_chunk(batch, noise=noise)

    def _save_pretrained(self, save_directory: Path, state_dict=None) -> None:
        """``config.json`` + ``model.safetensors`` without the frozen layer (rebuilt from the config)."""
        from huggingface_hub.constants import SAFETENSORS_SINGLE_FILE
        from safetensors.torch import save_file

        self.config._save_pretrained(save_directory)
        sd = state_dict if state_dict is not None else self.state_dict()
        save_file({k: v.detach().contiguous().cpu() for k, v in sd.items() if not k.startswith("renderer.")},
                  str(Path(save_directory) / SAFETENSORS_SINGLE_FILE))
