"""A lost camera (black image, zero depth) never crashes a row and never gives NaN; ARGUS renders from the rest."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_train

from runner.build import build

pytestmark = pytest.mark.usefixtures("one_thread")


def _env_obs(item: dict, lose: str | None = None) -> dict:
    """The dataset item's last frame as a benchmark env observation, camera ``lose`` black with zero depth."""
    obs = {}
    for k, v in item.items():
        if k.endswith("_is_pad") or not k.startswith(("observation.", "camera.")):
            continue
        x = v[-1]
        if k.startswith("observation.images."):
            x = (x.permute(1, 2, 0) * 255).round().to(torch.uint8)
        obs[k] = x.numpy().copy()
    if lose is not None:
        obs[f"observation.images.{lose}"][:] = 0
        if f"observation.depth.{lose}" in obs:  # a row that reads no depth has none in its dataset
            obs[f"observation.depth.{lose}"][:] = 0
    return obs


@pytest.mark.parametrize("experiment, preprocess", [("smoke", "none"), ("smoke", "argus"), ("smoke", "kyc"),
                                                    ("smoke_dda", "none"), ("smoke_dda", "argus")])
def test_a_lost_camera_never_crashes_a_row(synthetic_data_dir, tmp_path, experiment, preprocess):
    cfg = compose_train([f"experiment={experiment}", f"paths.data_dir={synthetic_data_dir}", f"output_dir={tmp_path}",
                         "progress=false", f"preprocess={preprocess}"])
    b = build(cfg)
    policy, item = b["policy"].eval(), b["dataset"][5]
    for lose in ("cam1", "cam0"):
        policy.reset()
        acts = [policy.select_action(_env_obs(item, lose)) for _ in range(3)]
        assert all(bool(torch.isfinite(a).all()) for a in acts), (preprocess, lose)
    obs = _env_obs(item, "cam0")
    obs = _env_obs(item, "cam1") | {k: v for k, v in obs.items() if k.endswith("cam0")}
    policy.reset()
    both = policy.select_action(obs)  # every camera lost: still an action, finite
    assert bool(torch.isfinite(both).all())


def test_argus_preprocess_renders_a_lost_camera_as_the_other_alone(synthetic_data_dir, tmp_path):
    from policies.common import gather_views, obs_to_batch

    b = build(compose_train(["experiment=smoke", f"paths.data_dir={synthetic_data_dir}", f"output_dir={tmp_path}",
                             "progress=false", "preprocess=argus"]))
    pre = b["policy"].eval().preprocess
    batch = {k: v[:, None] for k, v in obs_to_batch(_env_obs(b["dataset"][5], "cam1"), "cpu").items()}
    v = gather_views(batch, pre.cameras, depth=True)
    valid = pre.view_mask(batch, v["images"], v["depth"])
    assert valid.tolist() == [[[True, False]]]
    view = pre(batch)["views"][:, 0, 0]
    out = pre.layer(batch["observation.images.cam0"], batch["camera.cam0.K"].view(1, 1, 3, 3),
                    batch["camera.cam0.T_world_cam"].view(1, 1, 4, 4), depth=batch["observation.depth.cam0"])
    assert bool(torch.isfinite(view).all())
    torch.testing.assert_close(view[:, :3], out.image)
