"""``argus_diffusion``: LeRobot's DiffusionConfig plus the ARGUS layer that makes its one image."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

from lerobot_policy_argus.canonical import CANONICAL_KEY, ArgusViewSettings


@PreTrainedConfig.register_subclass("argus_diffusion")
@dataclass
class ArgusDiffusionConfig(DiffusionConfig, ArgusViewSettings):
    """The raw cameras (RGB, depth maps, calibration) go through ARGUS; the diffusion head sees only the
    canonical view (``observation.images.canonical``) and the state.

    ARGUS settings (:class:`~lerobot_policy_argus.canonical.ArgusViewSettings`): ``cameras``; ``reconstruction`` ("depth": sensor depth, or VGGT weights: a file, an
    exported directory or a hub id); the canonical camera framing ``canonical_box`` from
    ``canonical_direction`` (azimuth, elevation) with ``canonical_fov_deg`` and ``canonical_margin`` at
    ``canonical_image_size``; ``workspace`` crop; ``splat_radius_m``. ``depth_unit``: the unit depth maps
    arrive in (LeRobot datasets default to "mm"). ``calibration_file``: for fixed, calibrated cameras
    (``python -m argus.calibration`` format), used when a batch carries no ``camera.*`` keys.
    """

    # the canonical view is rendered in [0, 1]; no dataset statistics exist for it
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=lambda: {
        "VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.MIN_MAX, "ACTION": NormalizationMode.MIN_MAX})
    crop_ratio: float = 0.9
    pretrained_backbone_weights: str | None = None

    def __post_init__(self) -> None:
        if self.depth_unit not in ("m", "mm"):
            raise ValueError(f"depth_unit must be 'm' or 'mm'; got {self.depth_unit!r}")
        h, w = (int(s) for s in self.canonical_image_size)
        self.crop_shape = (int(h * self.crop_ratio), int(w * self.crop_ratio)) if self.crop_ratio < 1 else None
        super().__post_init__()

    def set_dataset_feature_metadata(self, features: dict[str, Any]) -> None:
        """After LeRobot inferred the inputs from a dataset: the raw streams stay declared (ARGUS reads them),
        the canonical view is added; only it reaches the diffusion head (:attr:`image_features`)."""
        h, w = (int(s) for s in self.canonical_image_size)
        self.input_features = {**(self.input_features or {}), CANONICAL_KEY: PolicyFeature(FeatureType.VISUAL, (3, h, w))}

    @property
    def image_features(self) -> dict[str, PolicyFeature]:
        return {k: v for k, v in (self.input_features or {}).items() if k == CANONICAL_KEY}

    def validate_features(self) -> None:
        if CANONICAL_KEY not in (self.input_features or {}):
            self.set_dataset_feature_metadata({})
        raw = [f"observation.images.{c}" for c in self.cameras]
        missing = [k for k in raw if k not in self.input_features]
        if missing:
            raise ValueError(f"argus_diffusion: cameras {self.cameras} need {missing} in the dataset (policy.cameras=...)")
        if self.reconstruction == "depth":
            need = [f"observation.depth.{c}" for c in self.cameras if f"observation.depth.{c}" not in self.input_features]
            if need:
                raise ValueError(f"argus_diffusion with reconstruction=depth needs depth maps {need}; "
                                 "or use VGGT weights (policy.reconstruction=<weights>)")
