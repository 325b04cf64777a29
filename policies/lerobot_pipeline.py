"""LeRobot processor pipelines of the heads (``argus_dp``, ``argus_dda``) and the project's processor steps.

Pre-processor: rename (identity) -> add batch dim -> :class:`CalibrationStep` -> :class:`DepthToMetresStep`
-> device -> normaliser; post-processor: unnormaliser -> CPU. The (un)normaliser is LeRobot's, with every
feature type mapped to IDENTITY (``config.normalization_mapping``): the heads keep their min-max
normalisers inside the model (relative actions need the current state before normalising), so the
pipeline must not normalise a second time. The steps are there so that LeRobot's CLIs find the names
they override (``normalizer_processor``, ``device_processor``, ...). The ARGUS view (and any learned part
of it) stays inside the policy.

Calibration: a dataset's ``camera.<cam>.K`` / ``camera.<cam>.T_world_cam`` carry no ``observation.`` prefix
(argus.schema), and LeRobot's ``batch_to_transition`` keeps only ``observation.*`` and a fixed list of
metadata. :func:`batch_to_transition_with_calibration` keeps them as complementary data; pipelines built or
loaded here use it, and :func:`use_calibration_converter` (called by the LeRobot plugin) makes it the one
LeRobot's ``make_pre_post_processors`` gives a pipeline reloaded from a ``pretrained_model/`` folder
(``lerobot-train --policy.path`` / resume). LeRobot's rollout (``lerobot-eval``) passes an env's
``camera.<cam>.*`` as ``observation.camera.<cam>.*``. :class:`CalibrationStep` (saved in the pipeline's
JSON) takes them from either place and hands them to the policy as ``camera.<cam>.*``, with the time
axis of the images (LeRobot gives delta timestamps to ``observation.*`` keys only).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from lerobot.configs.types import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.processor import ProcessorStep, ProcessorStepRegistry
from lerobot.processor.converters import TransitionKey, batch_to_transition
from torch import Tensor

from argus.schema import (CAMERA_PREFIX, CANONICAL_VIEW, DEPTH_PREFIX, DEPTH_SCALE_TO_M, IMAGE_PREFIX, check_depth_unit,
                          image_key, is_calibration_key)

__all__ = ["ArgusCanonicalViewStep", "CalibrationStep", "DepthToMetresStep", "batch_to_transition_with_calibration",
           "load_pre_post_processors", "make_argus_pre_post_processors", "use_calibration_converter"]


def batch_to_transition_with_calibration(batch: dict[str, Any]):
    """LeRobot's ``batch_to_transition``, plus the batch's ``camera.*`` entries as complementary data."""
    transition = batch_to_transition(batch)
    cal = {k: v for k, v in batch.items() if k.startswith(CAMERA_PREFIX)}
    if cal:
        transition[TransitionKey.COMPLEMENTARY_DATA] = {**(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}), **cal}
    return transition


def use_calibration_converter() -> None:
    """Make :func:`batch_to_transition_with_calibration` the converter LeRobot's ``make_pre_post_processors`` gives
    reloaded pre-processors (it differs from LeRobot's only for batches with ``camera.*`` keys). Idempotent."""
    import lerobot.policies.factory as factory

    factory.batch_to_transition = batch_to_transition_with_calibration


def _time_steps(observation: Mapping[str, Any]) -> int | None:
    """T of ``[B, T, 3, H, W]`` images in ``observation`` (None: no time axis)."""
    for k, v in observation.items():
        if k.startswith(IMAGE_PREFIX) and isinstance(v, Tensor) and v.ndim == 5:
            return int(v.shape[1])
    return None


@ProcessorStepRegistry.register("argus_calibration")
@dataclass
class CalibrationStep(ProcessorStep):
    """``camera.<cam>.K`` ``(B, 9)`` / ``camera.<cam>.T_world_cam`` ``(B, 16)`` to the policy, whichever way they came.

    Takes them from complementary data (:func:`batch_to_transition_with_calibration`) or from the observation
    (``observation.camera.<cam>.*``, LeRobot's rollout) and leaves them in complementary data as
    ``camera.<cam>.*`` (``transition_to_batch`` returns them as batch keys; nothing normalises them). With
    ``[B, T, ...]`` images and ``[B, n]`` calibration (LeRobot datasets give ``camera.*`` no time axis) they
    are repeated to ``[B, T, n]``: a camera is fixed over the few steps a policy observes.
    """

    def __call__(self, transition):
        obs = dict(transition.get(TransitionKey.OBSERVATION) or {})
        comp = dict(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
        for k in [k for k in obs if is_calibration_key(k)]:
            comp.setdefault(k.removeprefix("observation."), obs.pop(k))
        T = _time_steps(obs)
        if T is not None:
            for k, v in comp.items():
                if is_calibration_key(k) and isinstance(v, Tensor) and v.ndim == 2:
                    comp[k] = v[:, None].expand(-1, T, -1)
        out = dict(transition)
        out[TransitionKey.OBSERVATION] = obs
        out[TransitionKey.COMPLEMENTARY_DATA] = comp
        return out

    def transform_features(self, features):
        obs = {k: v for k, v in features.get(PipelineFeatureType.OBSERVATION, {}).items() if not is_calibration_key(k)}
        return {**features, PipelineFeatureType.OBSERVATION: obs}


@ProcessorStepRegistry.register("argus_depth_to_metres")
@dataclass
class DepthToMetresStep(ProcessorStep):
    """``observation.depth.<cam>`` from ``depth_unit`` ("mm": LeRobot's default) to metres, what the heads read."""

    depth_unit: str = "mm"

    def __post_init__(self) -> None:
        check_depth_unit(self.depth_unit, "depth_unit")

    def __call__(self, transition):
        scale = DEPTH_SCALE_TO_M[self.depth_unit]
        obs = transition.get(TransitionKey.OBSERVATION)
        if scale == 1.0 or not obs:
            return transition
        out = dict(transition)
        out[TransitionKey.OBSERVATION] = {k: v * scale if k.startswith(DEPTH_PREFIX) and isinstance(v, Tensor) else v
                                          for k, v in obs.items()}
        return out

    def get_config(self) -> dict[str, Any]:
        return {"depth_unit": self.depth_unit}

    def transform_features(self, features):
        return features


def make_argus_pre_post_processors(config, dataset_stats: Mapping[str, Mapping[str, Any]] | None = None):
    """The pre / post pipelines of an ``argus_dp`` / ``argus_dda`` config (see the module docstring)."""
    from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

    s = make_default_policy_processor_steps(config, dataset_stats)
    pre, post = make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, CalibrationStep(), DepthToMetresStep(config.depth_unit),
                     s.to_device, s.normalize],
        output_steps=[s.unnormalize, s.to_cpu])
    pre.to_transition = batch_to_transition_with_calibration
    return pre, post


def load_pre_post_processors(config, path: str | Path, **kwargs):
    """LeRobot's ``make_pre_post_processors(config, pretrained_path=path)`` with the calibration-keeping converter."""
    from lerobot.policies.factory import make_pre_post_processors

    pre, post = make_pre_post_processors(config, pretrained_path=str(path), **kwargs)
    pre.to_transition = batch_to_transition_with_calibration
    return pre, post


CANONICAL_KEY = image_key(CANONICAL_VIEW)


@ProcessorStepRegistry.register("argus_canonical_view")
@dataclass
class ArgusCanonicalViewStep(ProcessorStep):
    """The ARGUS canonical view as a processor step, for LeRobot's *other* policies (diffusion, act, ...):
    raw ``observation.images.<cam>`` (+ depth in metres) and the ``camera.*`` calibration of a transition
    (put it after :class:`CalibrationStep` and :class:`DepthToMetresStep`) -> ``observation.images.canonical``
    ``[B, (T,) C, h, w]``, rendered by the same :class:`~policies.preprocess.ArgusPreprocess` train.py uses.

    Args:
        preprocess: its Hydra node or preset, as a head config's ``preprocess``
            (:func:`policies.base.preprocess_node`; None = the benchmark's ARGUS view).
    """

    preprocess: dict[str, Any] | str | None = None
    _layer: Any = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        from policies.base import preprocess_node

        self.preprocess = preprocess_node(self.preprocess)
        if not str(self.preprocess["_target_"]).endswith("ArgusPreprocess"):
            raise ValueError(f"argus_canonical_view needs an ArgusPreprocess node; got _target_={self.preprocess['_target_']}")

    def _module(self):
        if self._layer is None:  # built on first use: loading a pipeline stays cheap
            from policies.base import build_preprocess

            self._layer = build_preprocess(self.preprocess).eval()
        return self._layer

    @torch.no_grad()
    def __call__(self, transition):
        pre = self._module()
        obs = dict(transition.get(TransitionKey.OBSERVATION) or {})
        comp = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        batch = {**obs, **{k: v for k, v in comp.items() if is_calibration_key(k)}}
        timed = _time_steps(obs) is not None
        if not timed:  # the preprocessing takes [B, T, ...] streams
            batch = {k: v[:, None] if isinstance(v, Tensor) else v for k, v in batch.items()}
        dev = batch[image_key(pre.cameras[0])].device
        view = pre.to(dev)(batch)["views"][:, :, 0]  # [B, T, C, h, w]
        out = dict(transition)
        out[TransitionKey.OBSERVATION] = {**obs, CANONICAL_KEY: view if timed else view[:, 0]}
        return out

    def get_config(self) -> dict[str, Any]:
        return {"preprocess": self.preprocess}

    def transform_features(self, features):
        c, h, w = self._module().view_specs((1, 1))[CANONICAL_VIEW]
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        obs[CANONICAL_KEY] = PolicyFeature(type=FeatureType.VISUAL, shape=(c, h, w))
        return {**features, PipelineFeatureType.OBSERVATION: obs}
