"""Camera regions of the Meta-World benchmark: five regions (a)-(e), the ``fixed`` and ``diverse`` regimes.

Cameras are placed by the project's one spherical convention (:func:`argus.geometry.spherical_direction`:
azimuth counter-clockwise from world +x seen from above, elevation up from the xy-plane) about the task's
look-at point (:func:`argus_bench.metaworld.tasks.box_centre`, the centre of its working box), at a
distance in units of :func:`fit_distance` (where the box's bounding sphere just fills the view, so the
whole working volume stays in frame from every direction and every task is framed by one rule), and look
at a point within a few cm of the look-at point, world z up. Poses are
:class:`~argus_bench.cameras.CameraPose` (OpenCV ``T_world_cam`` through :func:`argus.geometry.look_at`), drawn
by the benchmarks' shared :mod:`argus_bench.cameras`.

In Meta-World's world the Sawyer's base is the origin and the table lies along +y: seen from the working
box the robot is at azimuth -90 degrees. The five regions spread over 135 degrees of azimuth, from the
robot's front-right corner (a, azimuth -36: the direction of Meta-World's own ``corner2`` / ``corner3``
cameras, which every task is built to be seen from) round the +x side to the far end of the table (e,
azimuth 72). Left out: the robot's side (azimuth -50 .. -130, where the arm and its base fill the view)
and the -x side (the hole of peg-insert-side and the opening of shelf-place face +x and -y). Shelf-place's
shelf hides the placement from (d) and (e) (its back faces them): that is the task, not the cameras.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from argus_bench import cameras as shared
from argus_bench.cameras import DEFAULT_FOVY, Band, CameraPose, Region, angle_between  # noqa: F401  (this module's API)


DISTANCE = (1.1, 1.25)
"""Camera distance to the look-at point, in units of :func:`fit_distance`: at 1 the working box's bounding sphere
fills the view; from 1.1 on, the box stays in frame with the look-at jitter (tested for every task)."""

REGIONS: dict[str, Region] = {
    name: Region(name, azimuth=az, elevation=el, half_azimuth=13.5, half_elevation=9.0, distance=DISTANCE)
    for name, az, el in (("a", -36.0, 42.0), ("b", -9.0, 38.0), ("c", 18.0, 44.0), ("d", 45.0, 38.0), ("e", 72.0, 44.0))
}
"""The five evaluation regions, 27 degrees apart; (a) at the robot's front-right corner, (e) at the far end."""

BAND = Band(azimuth=(-49.5, 85.5), elevation=(28.0, 56.0), distance=(1.1, 1.3))
"""The ``diverse`` regime's band: the regions' 135 degrees of azimuth, a little more elevation and distance."""

FIXED_SPHERICAL: tuple[tuple[float, float, float], tuple[float, float, float]] = ((-43.0, 44.0, 1.15), (-29.0, 39.0, 1.18))
"""The ``fixed`` regime's two cameras: (azimuth, elevation, distance in :func:`fit_distance` units) inside region (a)."""

REGIMES = ("fixed", "diverse")
SPECS = REGIMES + tuple(REGIONS)


def fit_distance(radius: float, fovy: float = DEFAULT_FOVY) -> float:
    """Distance (m) at which a sphere of ``radius`` (m) just fills a square view of ``fovy`` degrees."""
    if not radius > 0:
        raise ValueError(f"radius must be > 0 m; got {radius}")
    return float(radius / np.sin(np.deg2rad(fovy) / 2))


def pose_at(spherical: tuple[float, float, float], look_at: Sequence[float], fovy: float = DEFAULT_FOVY,
            unit: float = 1.0) -> CameraPose:
    """A camera at (azimuth, elevation, distance x ``unit`` m) about ``look_at`` [3], looking at it."""
    az, el, dist = spherical
    return CameraPose.from_spherical(az, el, dist * unit, look_at, fovy)


def sample_pair(spec: str, rng: np.random.Generator, look_at: Sequence[float], unit: float, fovy: float = DEFAULT_FOVY,
                min_separation: float | None = None) -> list[CameraPose]:
    """Two cameras of a regime / region (cam0 the one with the smaller azimuth), deterministic given ``rng``.

    ``unit``: the task's :func:`fit_distance` (m). ``fixed``: the two fixed cameras (``rng`` unused).
    Otherwise two draws at least ``min_separation`` degrees apart (10 in a region, 15 on the band; uniform
    over such pairs: :func:`argus_bench.cameras.draw_pair`), each looking at ``look_at`` moved by up to the
    region's ``target_jitter`` in x and y.
    """
    if spec not in SPECS:
        raise ValueError(f"cameras must be one of {list(SPECS)}; got {spec!r}")
    if spec == "fixed":
        return [pose_at(s, look_at, fovy, unit) for s in FIXED_SPHERICAL]
    src = BAND if spec == "diverse" else REGIONS[spec]
    sep = (15.0 if spec == "diverse" else 10.0) if min_separation is None else float(min_separation)
    return shared.draw_pair(src, rng, look_at, sep, fovy, unit)


def resolve_cameras(cameras: object, rng: np.random.Generator, look_at: Sequence[float], unit: float,
                    fovy: float = DEFAULT_FOVY) -> list[CameraPose]:
    """A camera pair from a spec: a regime / region name, or two :class:`CameraPose` (or dicts of one)."""
    return shared.resolve_cameras(cameras, lambda spec: sample_pair(spec, rng, look_at, unit, fovy), SPECS)


def spherical_of(pose: CameraPose, look_at: Sequence[float], unit: float = 1.0) -> tuple[float, float, float]:
    """(azimuth deg, elevation deg, distance / ``unit``) of a camera's eye about ``look_at``."""
    az, el, r = pose.spherical(look_at)
    return az, el, r / unit


def regions_azimuth_span() -> tuple[float, float]:
    """(lowest, highest) azimuth (degrees) covered by the union of the five regions."""
    return shared.azimuth_extent(REGIONS)
