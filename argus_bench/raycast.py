"""A tiny, geometrically consistent synthetic LeRobot v3 dataset for tests and CPU smoke runs.

The scene is a textured table plane (z = 0, world = robot base frame) with a red target disc and a
green end-effector marker. Each episode moves the end effector from a random start towards the
target; the action is the next end-effector target (xyz in the world frame) plus a gripper value
that closes near the target. Two (or more) pinhole cameras look at the table; images, z-depth and
per-frame calibration are written with the project's one schema (:mod:`argus.schema`:
``observation.images.<cam>``, depth maps ``observation.depth.<cam>`` in metres, ``camera.<cam>.T_world_cam``
(16,), ``camera.<cam>.K`` (9,)), so every preprocessing path runs on the format real runs use, without the
simulator (nothing here imports MuJoCo).
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch
from torch import Tensor

from argus.schema import ACTION, STATE, K_key, T_key, camera_features, depth_key, image_key, vector_features

from argus.cli import parse_typed, run_tool
from argus.geometry import intrinsics_from_fov, look_at, pixel_rays, spherical_direction

__all__ = ["render_plane_scene", "make_synthetic_dataset", "synthetic_camera"]


def synthetic_camera(
    azimuth_deg: float, elevation_deg: float = 55.0, radius: float = 0.9, fov_deg: float = 60.0,
    image_size: tuple[int, int] = (32, 32),
) -> tuple[Tensor, Tensor]:
    """Pinhole camera on a sphere around the table centre (``fov_deg`` vertical, as everywhere).

    Azimuth / elevation as :func:`argus.geometry.spherical_direction` (azimuth from +x, counter-clockwise
    from above). Returns ``K [3, 3]`` for ``image_size`` and ``T_world_cam [4, 4]`` (OpenCV axes).
    """
    h, w = image_size
    eye = (radius * spherical_direction(float(azimuth_deg), float(elevation_deg))).float()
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

    if regime not in ("fixed", "diverse"):
        raise ValueError(f"regime must be 'fixed' or 'diverse'; got {regime!r}")
    g = torch.Generator().manual_seed(seed)
    feats = vector_features(["x", "y", "z", "gripper"], ["x", "y", "z", "gripper"])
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
                STATE: torch.cat([ee, torch.tensor([grip])]).float().numpy(),
                ACTION: torch.cat([nxt, torch.tensor([1.0 if float((goal - nxt).norm()) < 0.05 else 0.0])]).float().numpy(),
                "task": "reach the red disc",
            }
            for cam, (K, T) in zip(cameras, cams):
                img, dep = render_plane_scene(K, T, image_size, target, ee[:2])
                frame[image_key(cam)] = (img.permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
                if depth:
                    frame[depth_key(cam)] = dep.float().numpy()[..., None]  # [H, W, 1] depth map
                if calibration:
                    frame[T_key(cam)] = T.reshape(16).float().numpy()
                    frame[K_key(cam)] = K.reshape(9).float().numpy()
            ds.add_frame(frame)
            ee = nxt
        ds.save_episode()
    ds.finalize()
    return LeRobotDataset(repo_id, root=root, depth_output_unit="m")  # every reader opens depth in metres


USAGE = ("python -m argus_bench.raycast root=<new dir> [episodes=8] [steps=24] [size=32] [regime=fixed|diverse] "
         "[seed=0] [repo_id=argus/synthetic]")
OPTIONS = {"root": str, "episodes": 8, "steps": 24, "size": 32, "regime": "fixed", "seed": 0, "repo_id": "argus/synthetic"}


def parse_args(argv: list[str]) -> dict:
    """``key=value`` arguments -> typed options (ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, required=("root",), usage=USAGE)
    for k in ("episodes", "steps", "size"):
        if a[k] < 1:
            raise ValueError(f"{k} must be >= 1; got {a[k]}")
    if a["regime"] not in ("fixed", "diverse"):
        raise ValueError(f"regime must be 'fixed' or 'diverse'; got {a['regime']!r}")
    return a


def main(argv: list[str] | None = None) -> int:
    """``python -m argus_bench.raycast root=<dir> ...``: write a tiny synthetic ARGUS dataset."""
    def body(a: dict) -> None:
        ds = make_synthetic_dataset(a["root"], a["episodes"], a["steps"], (a["size"], a["size"]), regime=a["regime"],
                                    seed=a["seed"], repo_id=a["repo_id"])
        print(f"wrote {ds.num_episodes} episodes ({ds.num_frames} frames) to {a['root']}")

    return run_tool(argv, parse_args, body, USAGE)


if __name__ == "__main__":
    sys.exit(main())
