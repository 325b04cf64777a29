"""Shared test fixtures: a tiny synthetic LeRobot dataset (two calibrated RGB-D cameras) and configs."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # train.py / eval.py / benchmarks live at the repository root
    sys.path.insert(0, str(REPO))


@pytest.fixture
def one_thread():
    """Run a test on one torch thread (2 shared cores: more threads are slower), then restore."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def synthetic_data_dir(tmp_path_factory) -> Path:
    """A data dir holding ``synthetic_fixed`` (6 episodes x 20 frames, 32x32, cam0/cam1, depth and
    calibration; the layout of ``configs/dataset/synthetic.yaml``) and ``nocalib`` (no camera.* features)."""
    from argus_bench.raycast import make_synthetic_dataset

    root = tmp_path_factory.mktemp("argus_data")
    make_synthetic_dataset(root / "synthetic_fixed", episodes=6, steps=20, image_size=(32, 32), seed=0,
                           repo_id="argus/synthetic_fixed")
    make_synthetic_dataset(root / "nocalib", episodes=2, steps=12, image_size=(32, 32), calibration=False, seed=1,
                           repo_id="argus/nocalib")
    return root


def compose_train(overrides: list[str]):
    """``configs/train.yaml`` composed with ``overrides`` (no Hydra run; tests set output_dir)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    import runner.schemas  # noqa: F401 - registers the policy config schemas configs/policy/*.yaml build on

    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        cfg = compose("train", overrides=overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)  # so ${hydra:runtime.choices.*} resolves as under @hydra.main
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg


@pytest.fixture(scope="session")
def bench_video_root(tmp_path_factory) -> Path:
    """``bench_dataset_root``'s twin (same seed and demonstrations) in LeRobot's video format."""
    from argus_bench.tabletop.dataset import GenerateConfig, generate

    root = tmp_path_factory.mktemp("argus_bench_video") / "bench_pick_place_fixed"
    generate(GenerateConfig(task="pick_place", regime="fixed", episodes=2, root=str(root), image_size=32, progress=False,
                            workers=0, image_writer_threads=0, video=True))
    return root


@pytest.fixture(scope="session")
def bench_dataset_root(tmp_path_factory) -> Path:
    """A 2-demonstration ``pick_place`` benchmark dataset at 32x32 (argus_bench.generate)."""
    from argus_bench.tabletop.dataset import GenerateConfig, generate

    root = tmp_path_factory.mktemp("argus_bench") / "bench_pick_place_fixed"
    generate(GenerateConfig(task="pick_place", regime="fixed", episodes=2, root=str(root), image_size=32, progress=False,
                            workers=0, image_writer_threads=0))
    return root


def env_obs(item: dict, t: int = -1) -> dict:
    """A benchmark-env-like observation (unbatched, uint8 HWC images, flat calibration) from a dataset item."""
    obs = {}
    for k, v in item.items():
        if k.endswith("_is_pad") or not k.startswith(("observation.", "camera.")):
            continue
        x = v[t]
        if k.startswith("observation.images."):
            x = (x.permute(1, 2, 0) * 255).round().to(torch.uint8)
        obs[k] = x.numpy()
    return obs
