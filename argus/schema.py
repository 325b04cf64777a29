"""The project's dataset schema: feature keys, calibration features and depth units, in one place.

Every LeRobot dataset the project writes or reads (benchmarks, imported real data, caches) has, per
camera ``<cam>`` (H x W the stored image size):

=================================  ===========  ===========  =====================================
key                                dtype        shape        meaning
=================================  ===========  ===========  =====================================
``observation.images.<cam>``       image/video  (H, W, 3)    RGB
``observation.depth.<cam>``        image/video  (H, W, 1)    z-depth, float32 metres as stored;
                                                             0 = no measurement (LeRobot depth
                                                             map: ``info.is_depth_map``)
``camera.<cam>.T_world_cam``       float32      (16,)        row-major OpenCV camera-to-world
``camera.<cam>.K``                 float32      (9,)         row-major intrinsics (stored size)
``observation.state``              float32      (S,)         the benchmark's proprioception
``action``                         float32      (A,)         the benchmark's action
=================================  ===========  ===========  =====================================

LeRobot 0.6 returns depth maps as ``(1, H, W)`` float32 in *millimetres* unless a dataset is opened
with ``depth_output_unit="m"``; :data:`STORED_DEPTH_UNIT` is what the files hold, and a feature's
``info.depth_unit`` says so. Calibration keys carry no ``observation.`` prefix: they are per-frame
metadata of the cameras, not something a policy sees (LeRobot's rollout passes an env's
``camera.<cam>.*`` through as ``observation.camera.<cam>.*``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

STATE = "observation.state"
ACTION = "action"
IMAGE_PREFIX = "observation.images."
DEPTH_PREFIX = "observation.depth."
CAMERA_PREFIX = "camera."
CANONICAL_VIEW = "canonical"
"""The camera name of ARGUS's rendered view (``observation.images.canonical``) in caches and LeRobot batches."""

DEPTH_UNITS = ("m", "mm")
STORED_DEPTH_UNIT = "m"
"""Depth maps are written in metres (float32, lossless)."""
DEPTH_SCALE_TO_M = {"m": 1.0, "mm": 1e-3}

T_INFO = (
    "T_world_cam: 4x4 camera-to-world rigid transform, flattened row-major (16,). Camera frame = "
    "OpenCV (x right, y down, z forward); world = {frame}, metres, z up."
)
K_INFO = (
    "K: 3x3 pinhole intrinsics in pixels of the stored image, flattened row-major (9,); pixel "
    "centres at integer + 0.5 (pixel (0, 0) covers [0, 1) x [0, 1))."
)
DEPTH_INFO = (
    "z-depth along the camera's optical axis, float32 metres as stored (LeRobot returns mm unless "
    "opened with depth_output_unit='m'); 0 = no measurement. Same size and camera as "
    "observation.images.<cam>."
)
ROBOT_BASE = "robot base frame"


def image_key(cam: str) -> str:
    """``observation.images.<cam>``."""
    return f"{IMAGE_PREFIX}{cam}"


def depth_key(cam: str) -> str:
    """``observation.depth.<cam>``."""
    return f"{DEPTH_PREFIX}{cam}"


def K_key(cam: str) -> str:
    """``camera.<cam>.K``."""
    return f"{CAMERA_PREFIX}{cam}.K"


def T_key(cam: str) -> str:
    """``camera.<cam>.T_world_cam``."""
    return f"{CAMERA_PREFIX}{cam}.T_world_cam"


def calibration_keys(cam: str) -> tuple[str, str]:
    """``(camera.<cam>.K, camera.<cam>.T_world_cam)``."""
    return K_key(cam), T_key(cam)


def camera_streams(cam: str, depth: bool = True, calibration: bool = True) -> list[str]:
    """Every key of one camera: image, then depth and calibration when asked."""
    return [image_key(cam)] + ([depth_key(cam)] if depth else []) + (list(calibration_keys(cam)) if calibration else [])


def cameras_in(features: Iterable[str]) -> list[str]:
    """Sorted camera names of a feature list / dict (those with ``observation.images.<cam>``)."""
    return sorted(k.removeprefix(IMAGE_PREFIX) for k in features if k.startswith(IMAGE_PREFIX))


def is_depth_key(key: str) -> bool:
    return key.startswith(DEPTH_PREFIX)


def is_calibration_key(key: str) -> bool:
    """``camera.<cam>.K`` / ``camera.<cam>.T_world_cam``, also with LeRobot's ``observation.`` pass-through prefix."""
    k = key.removeprefix("observation.")
    return k.startswith(CAMERA_PREFIX) and k.endswith((".K", ".T_world_cam"))


def check_depth_unit(unit: str, name: str = "depth_unit") -> str:
    if unit not in DEPTH_UNITS:
        raise ValueError(f"{name} must be one of {list(DEPTH_UNITS)}; got {unit!r}")
    return unit


def depth_unit_of(features: Mapping[str, Mapping[str, Any]], key: str) -> str:
    """The unit a dataset stores a depth feature in (``info.depth_unit``; metres when unrecorded)."""
    return str(((features[key].get("info") or {}).get("depth_unit")) or STORED_DEPTH_UNIT)


def K_feature(info: str = K_INFO) -> dict[str, Any]:
    return {"dtype": "float32", "shape": (9,), "names": [f"K{r}{c}" for r in range(3) for c in range(3)],
            "info": {"convention": info}}


def T_feature(frame: str = ROBOT_BASE) -> dict[str, Any]:
    return {"dtype": "float32", "shape": (16,), "names": [f"T{r}{c}" for r in range(4) for c in range(4)],
            "info": {"convention": T_INFO.format(frame=frame), "frame": frame}}


def camera_features(
    cameras: Sequence[str], image_size: tuple[int, int], depth: bool = True, calibration: bool = True, video: bool = False
) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of the camera streams: RGB, depth maps (``is_depth_map``) and calibration.

    The one schema of the project's datasets (benchmarks, synthetic and imported alike); ``video`` stores
    the image streams in LeRobot's video format instead of PNG / TIFF frames.
    """
    h, w = (int(s) for s in image_size)
    kind = "video" if video else "image"
    f: dict[str, dict[str, Any]] = {}
    for n in cameras:
        f[image_key(n)] = {"dtype": kind, "shape": (h, w, 3), "names": ["height", "width", "channels"]}
    for n in cameras if depth else ():
        f[depth_key(n)] = {"dtype": kind, "shape": (h, w, 1), "names": ["height", "width", "channels"],
                           "info": {"is_depth_map": True, "depth_unit": STORED_DEPTH_UNIT, "convention": DEPTH_INFO}}
    for n in cameras if calibration else ():
        f[T_key(n)] = T_feature()
        f[K_key(n)] = K_feature()
    return f


def vector_features(state_names: Sequence[str], action_names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``observation.state`` and ``action`` feature specs with their dimension names."""
    return {STATE: {"dtype": "float32", "shape": (len(state_names),), "names": list(state_names)},
            ACTION: {"dtype": "float32", "shape": (len(action_names),), "names": list(action_names)}}
