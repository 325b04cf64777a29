"""Processors of ``argus_dda`` (where LeRobot's ``make_pre_post_processors`` looks for them): :mod:`policies.lerobot_pipeline`'s
pipelines, shared with ``argus_dp``. The head normalises inside the model; the pipeline does not."""

from policies.lerobot_pipeline import make_argus_pre_post_processors as make_argus_dda_pre_post_processors

__all__ = ["make_argus_dda_pre_post_processors"]
