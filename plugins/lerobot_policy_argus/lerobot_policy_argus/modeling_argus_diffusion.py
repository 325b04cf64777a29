"""``ArgusDiffusionPolicy``: LeRobot's DiffusionPolicy behind the ARGUS layer (frozen, inside the policy)."""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.utils.constants import OBS_IMAGES
from torch import Tensor

from lerobot_policy_argus.configuration_argus_diffusion import CANONICAL_KEY, ArgusDiffusionConfig


def build_layer(config: ArgusDiffusionConfig):
    """The ARGUS layer an ``argus_diffusion`` config describes."""
    import argus
    from argus.reconstruction import DepthReconstruction, VGGTReconstruction

    rec = DepthReconstruction() if config.reconstruction == "depth" else VGGTReconstruction(config.reconstruction)
    cam = argus.CanonicalCamera.fit(config.canonical_box, tuple(config.canonical_direction), tuple(config.canonical_image_size),
                                    fov_deg=config.canonical_fov_deg, margin=config.canonical_margin)
    return argus.ARGUS(rec, cam, workspace=config.workspace, radius_world=config.splat_radius_m).eval()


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
        self.argus = build_layer(config).requires_grad_(False)
        self._fixed: dict[str, Tensor] | None = None
        if config.calibration_file:
            from argus.calibration import load_calibration_file

            _, cams = load_calibration_file(config.calibration_file)
            missing = [c for c in config.cameras if c not in cams]
            if missing:
                raise ValueError(f"calibration_file {config.calibration_file} lacks cameras {missing}")
            self._fixed = {f"camera.{c}.{k}": torch.tensor(cams[c][k], dtype=torch.float32).reshape(-1)
                           for c in config.cameras for k in ("K", "T_world_cam")}
            self._fixed_size = {c: tuple(cams[c]["image_size"]) for c in config.cameras}

    def get_optim_params(self) -> dict:
        return self.diffusion.parameters()

    def _calibration(self, batch: dict[str, Tensor], key: str, c: str, n: int, hw: tuple[int, int]) -> Tensor:
        if key in batch:
            return batch[key].reshape(n, -1).float()
        if self._fixed is None:
            raise ValueError(f"argus_diffusion needs {key} in the batch (a calibrated dataset: python -m argus.calibration "
                             "import ...) or policy.calibration_file for fixed cameras")
        v = self._fixed[key]
        if key.endswith(".K") and tuple(self._fixed_size[c]) != tuple(hw):
            from argus.calibration import rescale_K

            v = torch.as_tensor(rescale_K(v.reshape(3, 3).double().numpy(), self._fixed_size[c], hw), dtype=torch.float32).reshape(-1)
        return v.to(batch[f"observation.images.{c}"].device).expand(n, -1)

    @torch.no_grad()
    def with_canonical(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The batch with ``observation.images.canonical`` ``[B, (T,) 3, h, w]`` rendered by the layer."""
        cfg = self.config
        first = batch[f"observation.images.{cfg.cameras[0]}"]
        lead = first.shape[:-3]  # (B,) or (B, T)
        n = int(torch.tensor(lead).prod())
        H, W = first.shape[-2:]
        imgs = torch.stack([batch[f"observation.images.{c}"].reshape(n, 3, H, W) for c in cfg.cameras], 1)
        # calibration has no time axis (not an observation.* key): repeat it over the observation steps
        reps = n // int(lead[0]) if len(lead) > 1 else 1
        K = torch.stack([self._calibration(batch, f"camera.{c}.K", c, int(lead[0]), (H, W)).repeat_interleave(reps, 0)
                         for c in cfg.cameras], 1).reshape(n, -1, 3, 3)
        T = torch.stack([self._calibration(batch, f"camera.{c}.T_world_cam", c, int(lead[0]), (H, W)).repeat_interleave(reps, 0)
                         for c in cfg.cameras], 1).reshape(n, -1, 4, 4)
        depth = None
        if cfg.reconstruction == "depth":
            depth = torch.stack([batch[f"observation.depth.{c}"].reshape(n, H, W) for c in cfg.cameras], 1).float()
            if cfg.depth_unit == "mm":
                depth = depth / 1000.0
        out = self.argus(imgs.float().clamp(0, 1), K, T, depth=depth).image
        batch = dict(batch)
        batch[CANONICAL_KEY] = out.reshape(*lead, *out.shape[1:])
        return batch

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
        save_file({k: v.detach().contiguous().cpu() for k, v in sd.items() if not k.startswith("argus.")},
                  str(Path(save_directory) / SAFETENSORS_SINGLE_FILE))
