"""Camera poses, intrinsics and the benchmark's camera regions.

A camera is placed by spherical coordinates about the workspace centre: azimuth (degrees,
counter-clockwise seen from above, 0 = the head of the table, i.e. the +x end opposite the robot
base, looking back at the robot), elevation (degrees above the table plane) and distance (m).
It always looks at a point of the workspace (``target``) with the world z axis up.

Poses are OpenCV ``T_world_cam`` (camera-to-world; x right, y down, z forward), computed with
:func:`argus.geometry.look_at` so the whole project shares one convention. MuJoCo's own camera
frame is converted once, in :func:`mujoco_cam_quat`.

Regions (the paper's figure): five ellipses (a)-(e) in (azimuth, elevation) along the table
perimeter, (a) at the head of the table; each evaluation episode samples a *pair* of cameras
from one region. Training regimes: ``fixed`` (two fixed poses inside region (a)) and
``diverse`` (a new random pair anywhere on the perimeter band for every demonstration).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from argus_bench.tabletop.scene import WORKSPACE_CENTER
from argus.geometry import intrinsics_from_fov, look_at, spherical_direction

DEFAULT_FOVY = 45.0
"""Vertical field of view (degrees) of every benchmark camera."""


@dataclass(frozen=True)
class CameraPose:
    """A pinhole camera at ``eye`` looking at ``target`` (world frame, metres), world z up."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float] = tuple(WORKSPACE_CENTER)  # type: ignore[assignment]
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
    def from_spherical(
        cls,
        azimuth: float,
        elevation: float,
        distance: float,
        target: Sequence[float] = tuple(WORKSPACE_CENTER),
        fovy: float = DEFAULT_FOVY,
    ) -> CameraPose:
        """Camera at (azimuth, elevation) degrees and ``distance`` m from ``target``
        (:func:`argus.geometry.spherical_direction`: azimuth from +x, counter-clockwise from above)."""
        tgt = np.asarray(target, float)
        eye = tgt + distance * spherical_direction(float(azimuth), float(elevation)).numpy()
        return cls(tuple(float(v) for v in eye), tuple(float(v) for v in tgt), float(fovy))

    def spherical(self) -> tuple[float, float, float]:
        """(azimuth deg, elevation deg, distance m) of the eye about the workspace centre."""
        return spherical_coords(np.asarray(self.eye) - WORKSPACE_CENTER)

    def T_world_cam(self) -> np.ndarray:
        """OpenCV camera-to-world pose ``[4, 4]`` (float64)."""
        eye = torch.tensor(self.eye, dtype=torch.float64)
        tgt = torch.tensor(self.target, dtype=torch.float64)
        up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
        return look_at(eye, tgt, up).numpy()

    def K(self, height: int, width: int) -> np.ndarray:
        """Intrinsics ``[3, 3]`` (float64) for a ``height x width`` image (pixel centres at +0.5)."""
        return intrinsics(self.fovy, height, width)


def spherical_coords(v: np.ndarray) -> tuple[float, float, float]:
    """(azimuth deg, elevation deg, norm) of a vector ``[3]``."""
    r = float(np.linalg.norm(v))
    return float(np.degrees(np.arctan2(v[1], v[0]))), float(np.degrees(np.arcsin(v[2] / r))), r


def intrinsics(fovy_deg: float, height: int, width: int) -> np.ndarray:
    """Pinhole ``K`` of a MuJoCo camera: fy = (H/2)/tan(fovy/2), fx = fy (square pixels), c = (W/2, H/2)."""
    return intrinsics_from_fov(fovy_deg, (height, width), dtype=torch.float64).numpy()


def mujoco_cam_quat(T_world_cam: np.ndarray) -> np.ndarray:
    """MuJoCo camera orientation quaternion (w, x, y, z) for an OpenCV ``T_world_cam``."""
    import mujoco

    # MuJoCo cameras look along -z with +y up: R_world_mjcam = R_world_cv @ diag(1, -1, -1).
    R = T_world_cam[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return q


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class Region:
    """An ellipse in (azimuth, elevation) degrees, with a distance range, from which cameras are drawn."""

    name: str
    azimuth: float
    elevation: float
    half_azimuth: float
    half_elevation: float
    distance: tuple[float, float] = (0.6, 0.72)
    target_jitter: float = 0.03
    """Look-at points are drawn uniformly in a square of this half-size (m) around the workspace centre."""

    def contains(self, azimuth: float, elevation: float) -> bool:
        da = _wrap(azimuth - self.azimuth) / self.half_azimuth
        de = (elevation - self.elevation) / self.half_elevation
        return da * da + de * de <= 1.0 + 1e-9

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """(azimuth, elevation, distance) uniform over the ellipse's area and the distance range."""
        r, t = np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        az = self.azimuth + self.half_azimuth * r * np.cos(t)
        el = self.elevation + self.half_elevation * r * np.sin(t)
        return float(_wrap(az)), float(el), float(rng.uniform(*self.distance))

    def sample_pair(
        self, rng: np.random.Generator, min_separation: float = 10.0, fovy: float = DEFAULT_FOVY
    ) -> list[CameraPose]:
        """Two camera poses in the region, at least ``min_separation`` degrees apart (cam0 left of cam1)."""
        return _sample_pair(self.sample, self.target_jitter, rng, min_separation, fovy)

    def azimuth_range(self) -> tuple[float, float]:
        return self.azimuth - self.half_azimuth, self.azimuth + self.half_azimuth


@dataclass(frozen=True)
class Band:
    """The perimeter band of the ``diverse`` regime: an azimuth x elevation x distance box."""

    azimuth: tuple[float, float] = (-30.0, 190.0)
    elevation: tuple[float, float] = (22.0, 60.0)
    distance: tuple[float, float] = (0.56, 0.8)
    target_jitter: float = 0.04

    def contains(self, azimuth: float, elevation: float) -> bool:
        a0, a1 = self.azimuth
        a = azimuth if a0 <= azimuth <= a1 else azimuth + 360.0
        return a0 - 1e-9 <= a <= a1 + 1e-9 and self.elevation[0] - 1e-9 <= elevation <= self.elevation[1] + 1e-9

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        # uniform in azimuth and in sin(elevation): uniform over the spherical band's area
        s = rng.uniform(*np.sin(np.deg2rad(self.elevation)))
        return (
            float(_wrap(rng.uniform(*self.azimuth))),
            float(np.degrees(np.arcsin(s))),
            float(rng.uniform(*self.distance)),
        )

    def sample_pair(
        self, rng: np.random.Generator, min_separation: float = 15.0, fovy: float = DEFAULT_FOVY
    ) -> list[CameraPose]:
        return _sample_pair(self.sample, self.target_jitter, rng, min_separation, fovy)


def _angle_between(p: tuple[float, float, float], q: tuple[float, float, float]) -> float:
    def unit(az: float, el: float) -> np.ndarray:
        a, e = np.deg2rad(az), np.deg2rad(el)
        return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])

    return float(np.degrees(np.arccos(np.clip(unit(p[0], p[1]) @ unit(q[0], q[1]), -1.0, 1.0))))


def _sample_pair(sample, jitter: float, rng: np.random.Generator, min_sep: float, fovy: float) -> list[CameraPose]:
    p = sample(rng)
    for _ in range(1000):
        q = sample(rng)
        if _angle_between(p, q) >= min_sep:
            break
    else:  # pragma: no cover - regions are far wider than min_sep
        raise RuntimeError("could not sample two cameras far enough apart")
    if _wrap(q[0] - p[0]) < 0:  # cam0 is the one with the smaller azimuth
        p, q = q, p
    poses = []
    for az, el, dist in (p, q):
        tgt = WORKSPACE_CENTER + np.array([*rng.uniform(-jitter, jitter, 2), 0.0])
        poses.append(CameraPose.from_spherical(az, el, dist, tgt, fovy))
    return poses


REGIONS: dict[str, Region] = {
    "a": Region("a", azimuth=0.0, elevation=40.0, half_azimuth=16.0, half_elevation=9.0),
    "b": Region("b", azimuth=40.0, elevation=36.0, half_azimuth=16.0, half_elevation=9.0),
    "c": Region("c", azimuth=80.0, elevation=42.0, half_azimuth=16.0, half_elevation=9.0),
    "d": Region("d", azimuth=120.0, elevation=36.0, half_azimuth=16.0, half_elevation=9.0),
    "e": Region("e", azimuth=160.0, elevation=44.0, half_azimuth=16.0, half_elevation=9.0),
}
"""The five evaluation regions along the table perimeter; (a) is at the head of the table."""

BAND = Band()
"""Where the ``diverse`` regime draws its cameras (contains all five regions)."""

FIXED_POSES: tuple[CameraPose, CameraPose] = (
    CameraPose.from_spherical(-7.0, 42.0, 0.65),
    CameraPose.from_spherical(8.0, 37.0, 0.67),
)
"""The ``fixed`` regime's two cameras (both inside region (a))."""

REGIMES = ("fixed", "diverse")


@dataclass
class CameraSampler:
    """Draws camera pairs for a regime (``fixed``/``diverse``) or an evaluation region (``a``-``e``)."""

    spec: str
    fovy: float = DEFAULT_FOVY
    _valid: tuple[str, ...] = field(default=REGIMES + tuple(REGIONS), init=False, repr=False)

    def __post_init__(self) -> None:
        if self.spec not in self._valid:
            raise ValueError(f"cameras must be one of {list(self._valid)}; got {self.spec!r}")

    def sample(self, rng: np.random.Generator) -> list[CameraPose]:
        if self.spec == "fixed":
            return [CameraPose(p.eye, p.target, self.fovy) for p in FIXED_POSES]
        if self.spec == "diverse":
            return BAND.sample_pair(rng, fovy=self.fovy)
        return REGIONS[self.spec].sample_pair(rng, fovy=self.fovy)


def resolve_cameras(cameras: object, rng: np.random.Generator, fovy: float = DEFAULT_FOVY) -> list[CameraPose]:
    """Camera pair from a spec: a regime/region name, or two :class:`CameraPose` (or 4x4 ``T_world_cam``)."""
    if isinstance(cameras, str):
        return CameraSampler(cameras, fovy).sample(rng)
    if isinstance(cameras, Sequence) and len(cameras) == 2:
        out = []
        for c in cameras:
            if isinstance(c, CameraPose):
                out.append(c)
            elif isinstance(c, dict):
                out.append(CameraPose(**c))
            else:
                raise ValueError(
                    f"cameras entries must be CameraPose or dict(eye=, target=, fovy=); got {type(c).__name__}"
                )
        return out
    raise ValueError(
        f"cameras must be one of {list(REGIMES + tuple(REGIONS))} or a pair of CameraPose; got {cameras!r}"
    )


def regions_azimuth_span() -> float:
    """Total azimuth (degrees) covered by the union of the five regions."""
    lo = min(r.azimuth_range()[0] for r in REGIONS.values())
    hi = max(r.azimuth_range()[1] for r in REGIONS.values())
    return hi - lo
