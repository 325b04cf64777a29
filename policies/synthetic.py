"""A tiny, geometrically consistent synthetic LeRobot v3 dataset for tests and CPU smoke runs.

The scene is a textured table plane (z = 0, world = robot base frame) with a red target disc and a
green end-effector marker. Each episode moves the end effector from a random start towards the
target; the action is the next end-effector target (xyz in the world frame) plus a gripper value
that closes near the target. Two (or more) pinhole cameras look at the table; images, z-depth and
per-frame calibration are written with the MuJoCo benchmark's schema
(:func:`argus_bench.tabletop.dataset.camera_features`: ``observation.images.<cam>``, depth maps
``observation.depth.<cam>`` in metres, ``camera.<cam>.T_world_cam`` (16,), ``camera.<cam>.K`` (9,)),
so every preprocessing path runs on the format real runs use, without the simulator.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from argus.geometry import intrinsics_from_fov, look_at, pixel_rays

__all__ = ["render_plane_scene", "make_synthetic_dataset", "synthetic_camera"]


def synthetic_camera(
    azimuth_deg: float, elevation_deg: float = 55.0, radius: float = 0.9, fov_deg: float = 60.0,
    image_size: tuple[int, int] = (32, 32),
) -> tuple[Tensor, Tensor]:
    """Pinhole camera on a sphere around the table centre (``fov_deg`` vertical, as everywhere).

    Returns ``K [3, 3]`` for ``image_size`` and ``T_world_cam [4, 4]`` (OpenCV axes).
    """
    h, w = image_size
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    eye = torch.tensor([radius * math.cos(el) * math.cos(az), radius * math.cos(el) * math.sin(az), radius * math.sin(el)])
    T = look_at(eye, torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]))
    return intrinsics_from_fov(fov_deg, (h, w)), T


def render_plane_scene(
    K: Tensor, T_world_cam: Tensor, image_size: tuple[int, int], target_xy: Tensor, ee_xy: Tensor,
    target_radius: float = 0.06, ee_radius: float = 0.04,
) -> tuple[Tensor, Tensor]:
    """Ray-cast the table scene.

    Args:
        K: ``[3, 3]``; T_world_cam: ``[4, 4]``; target_xy, ee_xy: ``[2]`` world positions on z = 0.
    Returns:
        image ``[3, H, W]`` in [0, 1] and z-depth ``[H, W]`` in metres (0 where the ray misses).
    """
    h, w = image_size
    d_cam = pixel_rays(K, h, w)  # [H, W, 3], z = 1
    d = d_cam @ T_world_cam[:3, :3].T
    o = T_world_cam[:3, 3]
    t = -o[2] / d[..., 2]
    hit = t > 0
    p = o + t[..., None] * d  # [H, W, 3]
    checker = ((torch.floor(p[..., 0] / 0.2) + torch.floor(p[..., 1] / 0.2)) % 2).float()
    img = torch.stack([0.35 + 0.3 * checker, 0.35 + 0.3 * checker, 0.45 + 0.3 * checker], 0)
    in_target = (p[..., :2] - target_xy).norm(dim=-1) < target_radius
    in_ee = (p[..., :2] - ee_xy).norm(dim=-1) < ee_radius
    img = torch.where(in_target, torch.tensor([0.9, 0.1, 0.1])[:, None, None], img)
    img = torch.where(in_ee, torch.tensor([0.1, 0.9, 0.1])[:, None, None], img)
    img = torch.where(hit, img, torch.zeros(()))
    depth = torch.where(hit, t, torch.zeros(()))  # d_cam has z = 1, so t is z-depth
    return img.clamp(0, 1), depth


def make_synthetic_dataset(
    root: str | Path, episodes: int = 4, steps: int = 24, image_size: tuple[int, int] = (32, 32),
    cameras: tuple[str, ...] = ("cam0", "cam1"), calibration: bool = True, depth: bool = True,
    regime: str = "fixed", seed: int = 0, fps: int = 10, repo_id: str = "argus/synthetic",
):
    """Write a synthetic dataset to ``root`` (must not exist) and return the ``LeRobotDataset``.

    ``regime="diverse"`` jitters every camera per episode (azimuth +-25 deg, elevation +-10 deg);
    ``calibration=False`` leaves out the ``camera.*`` features (to exercise the error path).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from argus_bench.tabletop.dataset import camera_features, load_dataset

    if regime not in ("fixed", "diverse"):
        raise ValueError(f"regime must be 'fixed' or 'diverse'; got {regime!r}")
    g = torch.Generator().manual_seed(seed)
    feats = {
        "observation.state": {"dtype": "float32", "shape": (4,), "names": ["x", "y", "z", "gripper"]},
        "action": {"dtype": "float32", "shape": (4,), "names": ["x", "y", "z", "gripper"]},
    }
    feats.update(camera_features(list(cameras), image_size, depth=depth, calibration=calibration))
    ds = LeRobotDataset.create(repo_id=repo_id, fps=fps, features=feats, root=root, use_videos=False)
    base_az = [-60.0 + 120.0 * i / max(1, len(cameras) - 1) for i in range(len(cameras))] if len(cameras) > 1 else [0.0]
    for _ in range(episodes):
        target = (torch.rand(2, generator=g) - 0.5) * 0.4
        ee = torch.cat([(torch.rand(2, generator=g) - 0.5) * 0.4, torch.tensor([0.15])])
        goal = torch.cat([target, torch.tensor([0.02])])
        cams = []
        for i in range(len(cameras)):
            jitter = (torch.rand(2, generator=g) - 0.5) * torch.tensor([50.0, 20.0]) if regime == "diverse" else torch.zeros(2)
            cams.append(synthetic_camera(base_az[i] + float(jitter[0]), 55.0 + float(jitter[1]), image_size=image_size))
        for _t in range(steps):
            step = (goal - ee) * 0.25
            nxt = ee + step
            dist = float((goal - ee).norm())
            grip = 1.0 if dist < 0.05 else 0.0
            frame: dict = {
                "observation.state": torch.cat([ee, torch.tensor([grip])]).float().numpy(),
                "action": torch.cat([nxt, torch.tensor([1.0 if float((goal - nxt).norm()) < 0.05 else 0.0])]).float().numpy(),
                "task": "reach the red disc",
            }
            for cam, (K, T) in zip(cameras, cams):
                img, dep = render_plane_scene(K, T, image_size, target, ee[:2])
                frame[f"observation.images.{cam}"] = (img.permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
                if depth:
                    frame[f"observation.depth.{cam}"] = dep.float().numpy()[..., None]  # [H, W, 1] depth map
                if calibration:
                    frame[f"camera.{cam}.T_world_cam"] = T.reshape(16).float().numpy()
                    frame[f"camera.{cam}.K"] = K.reshape(9).float().numpy()
            ds.add_frame(frame)
            ee = nxt
        ds.save_episode()
    ds.finalize()
    return load_dataset(root, repo_id)


if __name__ == "__main__":  # pragma: no cover - CLI convenience
    import argparse

    ap = argparse.ArgumentParser(description="Write a tiny synthetic ARGUS dataset")
    ap.add_argument("root")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--steps", type=int, default=24)
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--regime", default="fixed")
    args = ap.parse_args()
    make_synthetic_dataset(args.root, args.episodes, args.steps, (args.size, args.size), regime=args.regime)
    np.set_printoptions(precision=3)
