"""Camera poses and camera regions shared by the benchmarks (:mod:`argus_bench.tabletop`, :mod:`argus_bench.metaworld`).

A camera is placed by the project's one spherical convention (:func:`argus.geometry.spherical_direction`:
azimuth in degrees counter-clockwise from world +x seen from above, elevation in degrees up from the
xy-plane) and a distance (m) about a look-at point, and looks at a point of the scene with world z up.
Poses are OpenCV ``T_world_cam`` (camera-to-world; x right, y down, z forward) through
:func:`argus.geometry.look_at`; MuJoCo's own camera frame is converted once, in :func:`mujoco_cam_quat`.

A benchmark defines its regions (:class:`Region`: ellipses in azimuth x elevation, each with a distance
range), the band of its ``diverse`` regime (:class:`Band`) and its look-at point; :func:`draw_pair` draws
an evaluation episode's or a demonstration's pair of cameras from either.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from argus.geometry import intrinsics_from_fov, invert_rigid, look_at, project_points, spherical_direction, transform_points

CAMERA_NAMES = ("cam0", "cam1")
"""The two calibrated cameras every benchmark places per episode (dataset keys ``observation.images.<name>``)."""

DEFAULT_FOVY = 45.0
"""Vertical field of view (degrees) of every benchmark camera."""

MIN_IMAGE_PX = 8
"""The smallest camera image the benchmarks render: every command that takes an image size checks against it."""


def wrap_azimuth(a: float) -> float:
    """An angle (degrees) in [-180, 180)."""
    return (a + 180.0) % 360.0 - 180.0


def spherical_coords(v: np.ndarray) -> tuple[float, float, float]:
    """(azimuth deg, elevation deg, norm) of a vector ``[3]``."""
    r = float(np.linalg.norm(v))
    return float(np.degrees(np.arctan2(v[1], v[0]))), float(np.degrees(np.arcsin(v[2] / r))), r


def angle_between(p: tuple[float, ...], q: tuple[float, ...]) -> float:
    """Angle (degrees) between two viewing directions given as (azimuth, elevation, ...)."""
    u, v = (spherical_direction(float(s[0]), float(s[1])).numpy() for s in (p, q))
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def intrinsics(fovy_deg: float, height: int, width: int) -> np.ndarray:
    """Pinhole ``K`` of a MuJoCo camera: fy = (H/2)/tan(fovy/2), fx = fy (square pixels), c = (W/2, H/2)."""
    return intrinsics_from_fov(fovy_deg, (height, width), dtype=torch.float64).numpy()


def world_to_pixels(points: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """World points ``[N, 3]`` -> pixel coordinates ``[N, 2]`` of an OpenCV camera ``T_world_cam [4, 4]``, ``K [3, 3]``
    (for figures; :mod:`argus.geometry` underneath)."""
    f64 = dict(dtype=torch.float64)
    cam = transform_points(invert_rigid(torch.as_tensor(T_world_cam, **f64)), torch.as_tensor(points, **f64))
    return project_points(cam, torch.as_tensor(K, **f64))[0].numpy()


def mujoco_cam_quat(T_world_cam: np.ndarray) -> np.ndarray:
    """MuJoCo camera orientation quaternion (w, x, y, z) for an OpenCV ``T_world_cam``."""
    import mujoco

    # MuJoCo cameras look along -z with +y up: R_world_mjcam = R_world_cv @ diag(1, -1, -1).
    R = T_world_cam[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return q


@dataclass(frozen=True)
class CameraPose:
    """A pinhole camera at ``eye`` looking at ``target`` (world frame, metres), world z up."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fovy: float = DEFAULT_FOVY

    def __post_init__(self) -> None:
        eye, tgt = np.asarray(self.eye, float), np.asarray(self.target, float)
        if eye.shape != (3,) or tgt.shape != (3,) or not (np.isfinite(eye).all() and np.isfinite(tgt).all()):
            raise ValueError(f"eye and target must be finite 3-vectors; got eye={self.eye}, target={self.target}")
        d = tgt - eye
        if np.linalg.norm(d) < 1e-6 or np.linalg.norm(d[:2]) < 1e-6:
            raise ValueError(
                f"eye must not be at or straight above the target; got eye={self.eye}, target={self.target}"
            )
        if not 1.0 <= self.fovy <= 170.0:
            raise ValueError(f"fovy must be in [1, 170] degrees; got {self.fovy}")

    @classmethod
    def from_spherical(cls, azimuth: float, elevation: float, distance: float, target: Sequence[float],
                       fovy: float = DEFAULT_FOVY) -> CameraPose:
        """Camera at (azimuth, elevation) degrees and ``distance`` m from ``target``, looking at it."""
        tgt = np.asarray(target, float)
        eye = tgt + distance * spherical_direction(float(azimuth), float(elevation)).numpy()
        return cls(tuple(float(v) for v in eye), tuple(float(v) for v in tgt), float(fovy))

    def spherical(self, about: Sequence[float]) -> tuple[float, float, float]:
        """(azimuth deg, elevation deg, distance m) of the eye about the point ``about`` [3]."""
        return spherical_coords(np.asarray(self.eye) - np.asarray(about))

    def T_world_cam(self) -> np.ndarray:
        """OpenCV camera-to-world pose ``[4, 4]`` (float64)."""
        eye = torch.tensor(self.eye, dtype=torch.float64)
        tgt = torch.tensor(self.target, dtype=torch.float64)
        up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
        return look_at(eye, tgt, up).numpy()

    def K(self, height: int, width: int) -> np.ndarray:
        """Intrinsics ``[3, 3]`` (float64) for a ``height x width`` image (pixel centres at +0.5)."""
        return intrinsics(self.fovy, height, width)


@dataclass(frozen=True)
class Region:
    """An ellipse in (azimuth, elevation) degrees, with a distance range, from which cameras are drawn."""

    name: str
    azimuth: float
    elevation: float
    half_azimuth: float
    half_elevation: float
    distance: tuple[float, float]
    target_jitter: float = 0.03
    """Look-at points are drawn uniformly in a square of this half-size (m) around the benchmark's look-at point."""

    def contains(self, azimuth: float, elevation: float) -> bool:
        da = wrap_azimuth(azimuth - self.azimuth) / self.half_azimuth
        de = (elevation - self.elevation) / self.half_elevation
        return da * da + de * de <= 1.0 + 1e-9

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """(azimuth, elevation, distance) uniform over the ellipse's area and the distance range."""
        r, t = np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        az = self.azimuth + self.half_azimuth * r * np.cos(t)
        el = self.elevation + self.half_elevation * r * np.sin(t)
        return float(wrap_azimuth(az)), float(el), float(rng.uniform(*self.distance))

    def azimuth_range(self) -> tuple[float, float]:
        return self.azimuth - self.half_azimuth, self.azimuth + self.half_azimuth


@dataclass(frozen=True)
class Band:
    """Where a ``diverse`` regime draws its cameras: an azimuth x elevation x distance box (azimuth may wrap)."""

    azimuth: tuple[float, float]
    elevation: tuple[float, float]
    distance: tuple[float, float]
    target_jitter: float = 0.04

    def contains(self, azimuth: float, elevation: float) -> bool:
        a0, a1 = self.azimuth
        a = (azimuth - a0 + 1e-9) % 360.0 - 1e-9  # azimuth from the band's start, in [-1e-9, 360)
        return a <= a1 - a0 + 1e-9 and self.elevation[0] - 1e-9 <= elevation <= self.elevation[1] + 1e-9

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        # uniform in azimuth and in sin(elevation): uniform over the spherical band's area
        s = rng.uniform(*np.sin(np.deg2rad(self.elevation)))
        return (
            float(wrap_azimuth(rng.uniform(*self.azimuth))),
            float(np.degrees(np.arcsin(s))),
            float(rng.uniform(*self.distance)),
        )


def azimuth_extent(regions: Mapping[str, Region]) -> tuple[float, float]:
    """(lowest, highest) azimuth (degrees) covered by the union of ``regions``."""
    return min(r.azimuth_range()[0] for r in regions.values()), max(r.azimuth_range()[1] for r in regions.values())


def draw_pair(source: Region | Band, rng: np.random.Generator, look_at: Sequence[float], min_separation: float,
              fovy: float = DEFAULT_FOVY, unit: float = 1.0, keep_first: bool = False,
              pose: type[CameraPose] = CameraPose) -> list[CameraPose]:
    """Two cameras of ``source`` at least ``min_separation`` degrees apart (cam0 the one with the smaller
    azimuth), each looking at ``look_at`` [3] moved by up to ``source.target_jitter`` m in x and y, at the
    drawn distance x ``unit`` m; deterministic given ``rng``.

    ``keep_first``: keep the first draw and redraw only the second until far enough (the tabletop's rule);
    else the pair is redrawn whole (uniform over such pairs; a first draw near a small region's centre may
    have no partner). ``pose``: the :class:`CameraPose` class to build.
    """
    p = source.sample(rng)
    for _ in range(1000):
        q = source.sample(rng)
        if angle_between(p, q) >= min_separation:
            break
        if not keep_first:
            p = source.sample(rng)
    else:
        raise RuntimeError(f"could not sample two cameras {min_separation} degrees apart in {source}")
    if wrap_azimuth(q[0] - p[0]) < 0:
        p, q = q, p
    centre, j = np.asarray(look_at, float), source.target_jitter
    return [pose.from_spherical(az, el, dist * unit, centre + np.array([*rng.uniform(-j, j, 2), 0.0]), fovy)
            for az, el, dist in (p, q)]


def resolve_cameras(cameras: object, sample: Callable[[str], list[CameraPose]], specs: Sequence[str],
                    pose: type[CameraPose] = CameraPose) -> list[CameraPose]:
    """A camera pair from a spec: a regime / region name (``sample(name)``), or two :class:`CameraPose` (or dicts
    of one, built as ``pose``). ``specs``: the names, for the error message."""
    if isinstance(cameras, str):
        return sample(cameras)
    if isinstance(cameras, Sequence) and len(cameras) == 2:
        out = []
        for c in cameras:
            if isinstance(c, CameraPose):
                out.append(c)
            elif isinstance(c, dict):
                out.append(pose(**c))
            else:
                raise ValueError(
                    f"cameras entries must be CameraPose or dict(eye=, target=, fovy=); got {type(c).__name__}"
                )
        return out
    raise ValueError(f"cameras must be one of {list(specs)} or a pair of CameraPose; got {cameras!r}")
