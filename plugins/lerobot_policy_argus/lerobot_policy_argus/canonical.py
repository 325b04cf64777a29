"""The ARGUS canonical view of a LeRobot batch: shared by the ``argus_diffusion`` policy and the
``argus_canonical_view`` processor step."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import torch
from torch import Tensor, nn

CANONICAL_KEY = "observation.images.canonical"


@dataclass
class ArgusViewSettings:
    """What the layer needs: cameras, reconstruction ("depth" or VGGT weights), canonical framing, workspace,
    point size, the unit depth maps arrive in, and an optional calibration file for fixed cameras."""

    cameras: list[str] = field(default_factory=lambda: ["cam0", "cam1"])
    reconstruction: str = "depth"
    canonical_box: list[list[float]] = field(default_factory=lambda: [[0.36, -0.2, 0.0], [0.64, 0.2, 0.12]])
    canonical_direction: list[float] = field(default_factory=lambda: [90.0, 55.0])
    canonical_image_size: list[int] = field(default_factory=lambda: [72, 72])
    canonical_fov_deg: float = 45.0
    canonical_margin: float = 0.08
    workspace: list[list[float]] | None = field(default_factory=lambda: [[0.28, -0.28, -0.02], [0.72, 0.28, 0.4]])
    splat_radius_m: float | None = 0.008
    depth_unit: str = "mm"
    calibration_file: str | None = None

    @classmethod
    def of(cls, obj: Any) -> ArgusViewSettings:
        """The settings carried by ``obj`` (a policy config or a processor step with the same field names)."""
        return cls(**{f.name: getattr(obj, f.name) for f in fields(cls)})


class CanonicalRenderer(nn.Module):
    """Frozen ARGUS layer: a batch's raw cameras -> ``observation.images.canonical`` ``[B, (T,) 3, h, w]``."""

    def __init__(self, settings: ArgusViewSettings) -> None:
        super().__init__()
        import argus
        from argus.reconstruction import DepthReconstruction, VGGTReconstruction

        if settings.depth_unit not in ("m", "mm"):
            raise ValueError(f"depth_unit must be 'm' or 'mm'; got {settings.depth_unit!r}")
        self.settings = settings
        rec = DepthReconstruction() if settings.reconstruction == "depth" else VGGTReconstruction(settings.reconstruction)
        cam = argus.CanonicalCamera.fit(settings.canonical_box, tuple(settings.canonical_direction),
                                        tuple(settings.canonical_image_size), fov_deg=settings.canonical_fov_deg,
                                        margin=settings.canonical_margin)
        self.layer = argus.ARGUS(rec, cam, workspace=settings.workspace, radius_world=settings.splat_radius_m).eval()
        self.layer.requires_grad_(False)
        self.fixed: dict[str, tuple[Tensor, tuple[int, int]]] = {}
        if settings.calibration_file:
            from argus.calibration import load_calibration_file

            _, cams = load_calibration_file(settings.calibration_file)
            missing = [c for c in settings.cameras if c not in cams]
            if missing:
                raise ValueError(f"calibration_file {settings.calibration_file} lacks cameras {missing}")
            for c in settings.cameras:
                for k in ("K", "T_world_cam"):
                    self.fixed[f"camera.{c}.{k}"] = (torch.tensor(cams[c][k], dtype=torch.float32).reshape(-1),
                                                     tuple(cams[c]["image_size"]))

    def _calibration(self, batch: Mapping[str, Tensor], key: str, b: int, hw: tuple[int, int], device) -> Tensor:
        for k in (key, f"observation.{key}"):  # a dataset's camera.* column, or lerobot-eval's pass-through of the env's
            if k in batch:
                return batch[k].reshape(b, -1).float()
        if key not in self.fixed:
            raise ValueError(f"the ARGUS view needs {key} in the batch (a calibrated dataset: python -m argus.calibration "
                             "import ...) or calibration_file=<cameras.yaml> for fixed cameras")
        v, size = self.fixed[key]
        if key.endswith(".K") and size != tuple(hw):
            from argus.calibration import rescale_K

            v = torch.as_tensor(rescale_K(v.reshape(3, 3).double().numpy(), size, hw), dtype=torch.float32).reshape(-1)
        return v.to(device).expand(b, -1)

    @torch.no_grad()
    def forward(self, batch: Mapping[str, Any]) -> dict[str, Any]:
        s = self.settings
        first = batch[f"observation.images.{s.cameras[0]}"]
        lead = tuple(first.shape[:-3])  # (B,) or (B, T)
        b, n = int(lead[0]), int(torch.tensor(lead).prod())
        H, W = first.shape[-2:]
        imgs = torch.stack([batch[f"observation.images.{c}"].reshape(n, 3, H, W) for c in s.cameras], 1)
        reps = n // b  # calibration has no time axis (not an observation.* key): repeat it over the steps
        cal = lambda k, c: self._calibration(batch, f"camera.{c}.{k}", b, (H, W), first.device).repeat_interleave(reps, 0)  # noqa: E731
        K = torch.stack([cal("K", c) for c in s.cameras], 1).reshape(n, -1, 3, 3)
        T = torch.stack([cal("T_world_cam", c) for c in s.cameras], 1).reshape(n, -1, 4, 4)
        depth = None
        if s.reconstruction == "depth":
            depth = torch.stack([batch[f"observation.depth.{c}"].reshape(n, H, W) for c in s.cameras], 1).float()
            depth = depth / 1000.0 if s.depth_unit == "mm" else depth
        out = self.layer(imgs.float().clamp(0, 1), K, T, depth=depth).image
        return {**batch, CANONICAL_KEY: out.reshape(*lead, *out.shape[1:])}
