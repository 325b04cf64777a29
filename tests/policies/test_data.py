"""Training data: the in-memory frames serve what LeRobot's own dataset serves, depth maps included."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import compose_train

from argus_bench.tabletop.dataset import load_dataset
from runner.build import build
from policies.stats import episode_bounds
from runner.frames import InMemoryFrames

pytestmark = pytest.mark.usefixtures("one_thread")


def test_episode_bounds_closed_form():
    start, end = episode_bounds(np.array([0, 0, 0, 3, 3, 7]))
    np.testing.assert_array_equal(start, [0, 0, 0, 3, 3, 5])
    np.testing.assert_array_equal(end, [3, 3, 3, 5, 5, 6])


def test_in_memory_frames_match_lerobot_and_render_the_same_views(synthetic_data_dir, tmp_path):
    root = synthetic_data_dir / "synthetic_fixed"
    cfg = compose_train(["experiment=smoke", f"paths.data_dir={synthetic_data_dir}", f"output_dir={tmp_path}",
                         "progress=false", "preprocess=argus"])
    pre = build(cfg)["preprocess"].eval()
    assert pre.use_depth  # the depth reconstruction reads the depth maps
    fps = load_dataset(root).meta.fps
    dts = {"observation.state": [-1 / fps, 0.0], "action": [i / fps for i in range(-1, 4)],
           "observation.images.cam0": [-1 / fps, 0.0], "observation.images.cam1": [-1 / fps, 0.0],
           "observation.depth.cam0": [-1 / fps, 0.0], "observation.depth.cam1": [-1 / fps, 0.0],
           "camera.cam0.K": [-1 / fps, 0.0], "camera.cam1.K": [-1 / fps, 0.0],
           "camera.cam0.T_world_cam": [-1 / fps, 0.0], "camera.cam1.T_world_cam": [-1 / fps, 0.0]}
    ref = load_dataset(root, delta_timestamps=dts)
    mem = InMemoryFrames(load_dataset(root), dts)
    assert len(mem) == len(ref) == 120
    for i in (0, 1, 18, 19, 20, 57):  # episode starts and ends: padding on both sides
        a, b = mem[i], ref[i]
        for k in dts:
            want = b[k][:, 0] if k.startswith("observation.depth.") else b[k]  # LeRobot: [T, 1, H, W] depth maps
            torch.testing.assert_close(a[k], want.to(a[k].dtype), msg=f"{k} at {i}")
            torch.testing.assert_close(a[f"{k}_is_pad"], b[f"{k}_is_pad"], msg=f"{k}_is_pad at {i}")
        assert float(a["observation.depth.cam0"].max()) > 0.3  # metres, not millimetres
        # the layer takes LeRobot's [B, T, 1, H, W] depth maps as they come
        va = pre({k: v[None] for k, v in a.items()})["views"]
        vb = pre({k: v[None] for k, v in b.items() if isinstance(v, torch.Tensor)})["views"]
        torch.testing.assert_close(va, vb)


def test_video_datasets_read_like_image_datasets(bench_dataset_root, bench_video_root, tmp_path):
    """The video twin of a dataset: the same frames after decoding (RGB within codec error, depth within
    the 12-bit log quantiser), in memory, in training with precomputed views, and in the cache."""
    from argus_bench.tabletop.dataset import load_dataset
    from runner.view_cache import ensure_cache

    png, vid = load_dataset(bench_dataset_root), load_dataset(bench_video_root)
    assert set(vid.meta.video_keys) == {"observation.images.cam0", "observation.images.cam1",
                                        "observation.depth.cam0", "observation.depth.cam1"}
    keys = {"observation.images.cam0": [0.0], "observation.depth.cam1": [0.0], "observation.state": [0.0]}
    a, b = InMemoryFrames(png, keys), InMemoryFrames(vid, keys)
    assert len(a) == len(b) == png.num_frames
    rgb = (a.data["observation.images.cam0"].float() - b.data["observation.images.cam0"].float()).abs().mean()
    d0, d1 = a.data["observation.depth.cam1"], b.data["observation.depth.cam1"]
    near = (d0 > 0) & (d0 < 2.5)
    assert float(rgb) < 8.0 and float(((d0 - d1).abs()[near] / d0[near]).max()) < 2e-3
    torch.testing.assert_close(a.data["observation.state"], b.data["observation.state"])
    for root in (bench_dataset_root, bench_video_root):
        over = ["experiment=smoke", "dataset=tabletop", f"dataset.root={root}", "preprocess=argus", "dataset.canonical.image_size=[32,32]",
                f"cache.root={tmp_path / 'cache'}", f"output_dir={tmp_path / root.parent.name}", "device=cpu", "progress=false"]
        from runner.train_loop import train

        assert len(train(compose_train(over + ["steps=2", "precompute_views=true"]))["losses"]) == 2
        cached = load_dataset(ensure_cache(compose_train(over)).dataset.root)
        assert "observation.images.canonical" in cached.meta.features and cached.num_frames == png.num_frames
