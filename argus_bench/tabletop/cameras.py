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

The pose, region and pair-drawing machinery is the benchmarks' shared :mod:`argus_bench.cameras`; this
module holds the tabletop's regions, band, fixed cameras and its defaults (the workspace centre).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from argus_bench import cameras as shared
from argus_bench.cameras import DEFAULT_FOVY, intrinsics, mujoco_cam_quat, spherical_coords  # noqa: F401  (this module's API)
from argus_bench.tabletop.scene import WORKSPACE_CENTER

_CENTRE = tuple(WORKSPACE_CENTER)


@dataclass(frozen=True)
class CameraPose(shared.CameraPose):
    """:class:`argus_bench.cameras.CameraPose` looking at the workspace centre unless told otherwise."""

    target: tuple[float, float, float] = _CENTRE

    @classmethod
    def from_spherical(cls, azimuth: float, elevation: float, distance: float, target: Sequence[float] = _CENTRE,
                       fovy: float = DEFAULT_FOVY) -> CameraPose:
        """Camera at (azimuth, elevation) degrees and ``distance`` m from ``target``
        (:func:`argus.geometry.spherical_direction`: azimuth from +x, counter-clockwise from above)."""
        return super().from_spherical(azimuth, elevation, distance, target, fovy)

    def spherical(self, about: Sequence[float] = _CENTRE) -> tuple[float, float, float]:
        """(azimuth deg, elevation deg, distance m) of the eye about the workspace centre (or ``about``)."""
        return super().spherical(about)


@dataclass(frozen=True)
class Region(shared.Region):
    """:class:`argus_bench.cameras.Region` at the tabletop's distances, drawing pairs about the workspace centre."""

    distance: tuple[float, float] = (0.6, 0.72)

    def sample_pair(
        self, rng: np.random.Generator, min_separation: float = 10.0, fovy: float = DEFAULT_FOVY
    ) -> list[CameraPose]:
        """Two camera poses in the region, at least ``min_separation`` degrees apart (cam0 left of cam1)."""
        return shared.draw_pair(self, rng, WORKSPACE_CENTER, min_separation, fovy, keep_first=True, pose=CameraPose)


@dataclass(frozen=True)
class Band(shared.Band):
    """The perimeter band of the ``diverse`` regime: an azimuth x elevation x distance box."""

    azimuth: tuple[float, float] = (-30.0, 190.0)
    elevation: tuple[float, float] = (22.0, 60.0)
    distance: tuple[float, float] = (0.56, 0.8)

    def sample_pair(
        self, rng: np.random.Generator, min_separation: float = 15.0, fovy: float = DEFAULT_FOVY
    ) -> list[CameraPose]:
        return shared.draw_pair(self, rng, WORKSPACE_CENTER, min_separation, fovy, keep_first=True, pose=CameraPose)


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

LOCAL_HALF_WIDTHS: tuple[float, float] = (16.0, 9.0)
"""(azimuth, elevation) half widths, degrees, of :func:`local_pair`'s window: those of the evaluation regions."""


def local_pair(rng: np.random.Generator, fovy: float = DEFAULT_FOVY) -> list[CameraPose]:
    """A camera pair inside a region-sized window centred at a random place on the band (3D-model training data).

    The band's pairs (``diverse``) are far apart (baseline median 0.62 m); a region's pairs are close (0.16 m).
    A model that learns depth in units of the known baseline must see both kinds; these pairs have the regions'
    baselines at every azimuth and elevation of the diverse regime.
    """
    ha, he = LOCAL_HALF_WIDTHS
    az = float(rng.uniform(BAND.azimuth[0] + ha, BAND.azimuth[1] - ha))
    el = float(rng.uniform(BAND.elevation[0] + he, BAND.elevation[1] - he))
    return Region("local", azimuth=az, elevation=el, half_azimuth=ha, half_elevation=he).sample_pair(rng, fovy=fovy)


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
    """Camera pair from a spec: a regime/region name, or two :class:`CameraPose` (or dicts of one)."""
    return shared.resolve_cameras(cameras, lambda spec: CameraSampler(spec, fovy).sample(rng), REGIMES + tuple(REGIONS),
                                  CameraPose)


def regions_azimuth_span() -> float:
    """Total azimuth (degrees) covered by the union of the five regions."""
    lo, hi = shared.azimuth_extent(REGIONS)
    return hi - lo
