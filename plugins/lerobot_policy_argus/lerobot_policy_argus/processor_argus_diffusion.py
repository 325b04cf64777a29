"""Processors of ``argus_diffusion``: LeRobot's diffusion pipelines, keeping the ``camera.*`` calibration.

LeRobot's ``batch_to_transition`` keeps only ``observation.*`` keys and a fixed list of metadata, so a
dataset's per-frame calibration would not reach the policy; the pre-processor built here carries the
``camera.*`` entries along as complementary data (``transition_to_batch`` puts them back). A pipeline
reloaded with ``--policy.path`` uses LeRobot's own converter again: there the policy falls back to its
``calibration_file`` (fixed, calibrated cameras) or says what is missing.
"""

from __future__ import annotations

from typing import Any

from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors
from lerobot.processor.converters import TransitionKey, batch_to_transition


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
