"""Processors of ``argus_diffusion``: LeRobot's diffusion pipelines, keeping the ``camera.*`` calibration.

LeRobot's ``batch_to_transition`` keeps only ``observation.*`` keys and a fixed list of metadata, so a
dataset's per-frame calibration would not reach the policy; the pre-processor built here carries the
``camera.*`` entries along as complementary data (``transition_to_batch`` puts them back). A pipeline
reloaded with ``--policy.path`` uses LeRobot's own converter again: there the policy falls back to its
``calibration_file`` (fixed, calibrated cameras) or says what is missing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from lerobot.configs.types import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors
from lerobot.processor import ProcessorStep, ProcessorStepRegistry
from lerobot.processor.converters import TransitionKey, batch_to_transition

from lerobot_policy_argus.canonical import CANONICAL_KEY, ArgusViewSettings, CanonicalRenderer


def batch_to_transition_with_calibration(batch: dict[str, Any]):
    """LeRobot's ``batch_to_transition``, plus the batch's ``camera.*`` entries as complementary data."""
    transition = batch_to_transition(batch)
    cal = {k: v for k, v in batch.items() if k.startswith("camera.")}
    if cal:
        transition[TransitionKey.COMPLEMENTARY_DATA] = {**(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}), **cal}
    return transition


def make_argus_diffusion_pre_post_processors(config, dataset_stats=None):
    pre, post = make_diffusion_pre_post_processors(config, dataset_stats)
    pre.to_transition = batch_to_transition_with_calibration
    return pre, post


@ProcessorStepRegistry.register("argus_canonical_view")
@dataclass
class ArgusCanonicalViewStep(ProcessorStep, ArgusViewSettings):
    """ARGUS as a LeRobot processor step: raw ``observation.images.<cam>`` (+ depth maps) and calibration
    -> ``observation.images.canonical``, so LeRobot's own policies (diffusion, act, ...) consume the
    canonical view online. Calibration comes from the transition's ``camera.*`` complementary data
    (:func:`batch_to_transition_with_calibration`) or from ``calibration_file``."""

    def __post_init__(self) -> None:
        self._renderer: CanonicalRenderer | None = None

    def __call__(self, transition):
        if self._renderer is None:  # built on first use: loading a pipeline stays cheap
            self._renderer = CanonicalRenderer(ArgusViewSettings.of(self))
        obs = dict(transition.get(TransitionKey.OBSERVATION) or {})
        cal = {k: v for k, v in (transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}).items() if k.startswith("camera.")}
        out = dict(transition)
        out[TransitionKey.OBSERVATION] = {**obs, CANONICAL_KEY: self._renderer({**obs, **cal})[CANONICAL_KEY]}
        return out

    def get_config(self) -> dict[str, Any]:
        return asdict(ArgusViewSettings.of(self))

    def transform_features(self, features):
        h, w = (int(v) for v in self.canonical_image_size)
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        obs[CANONICAL_KEY] = PolicyFeature(type=FeatureType.VISUAL, shape=(3, h, w))
        return {**features, PipelineFeatureType.OBSERVATION: obs}
