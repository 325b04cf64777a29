"""Calibration for datasets recorded without it, and a picture that shows whether it is right.

    python -m argus.calibration import root=<dataset> out=<new dataset> file=<cameras.yaml>
    python -m argus.calibration check root=<dataset> out=<dir> [frames=3]

``import`` writes ``camera.<cam>.K`` (9,) and ``camera.<cam>.T_world_cam`` (16,) on every frame of a copy
of the dataset with LeRobot's own ``lerobot.datasets.dataset_tools.add_features``; the conventions go
into ``info.json`` with the features. The file::

    frame: robot_base
    cameras:
      cam0: {K: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], T_world_cam: [[...], [...], [...], [0, 0, 0, 1]], image_size: [H, W]}

Per camera, K (the native ``K`` 3x3 in ARGUS's convention, pixel centres at +0.5) may also come as
OpenCV's calibration YAML (``camera_matrix: {rows, cols, data}`` or a 3x3 list, ``image_width``,
``image_height``) or ROS ``camera_info`` (``K``/``k`` flat 9, ``width``, ``height``), whose integer pixel
centres are shifted by +0.5; lens distortion (``distortion_coefficients`` / ``D``) must be zero or the
images declared ``rectified: true``; the extrinsic as ``T_world_cam`` (4x4, camera-to-world, OpenCV axes) or ``translation`` +
``quaternion_xyzw``. K is rescaled when the dataset's images are a pure rescale of the calibration's
(pixel centres at +0.5, as everywhere in ARGUS). Bad input exits with one line (code 2) and writes nothing.

``check`` draws, for a few frames, the points of every other camera's depth projected into each camera
with the calibration (coloured by depth) over its image: misregistered edges show a wrong calibration.
"""

from __future__ import annotations

import math
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from argus.cli import parse_kv, run, to_int, wants_help
from argus.schema import K_feature, K_key, T_feature, T_key, calibration_keys, cameras_in, depth_key, image_key

__all__ = ["CameraCalibration", "import_calibration", "load_calibration_file", "reprojection_check", "rescale_K"]



class CameraCalibration(dict):
    """``{"K": [3, 3], "T_world_cam": [4, 4], "image_size": (H, W)}`` for one camera (numpy float64)."""


def _matrix(x: Any, shape: tuple[int, int], what: str) -> np.ndarray:
    if isinstance(x, Mapping) and "data" in x:  # OpenCV FileStorage style {rows, cols, data}
        x = x["data"]
    a = np.asarray(x, dtype=np.float64)
    if a.size != shape[0] * shape[1]:
        raise ValueError(f"{what} must have {shape[0]}x{shape[1]} numbers; got shape {list(a.shape)}")
    a = a.reshape(shape)
    if not np.isfinite(a).all():
        raise ValueError(f"{what} must be finite; got {a.tolist()}")
    return a


def _quat_xyzw_to_R(q: Sequence[float], what: str) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or abs(n - 1) > 1e-3:
        raise ValueError(f"{what} quaternion_xyzw must be a finite unit quaternion; got {list(q)} (norm {n:.4g})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _camera(name: str, c: Mapping[str, Any]) -> CameraCalibration:
    where = f"cameras.{name}"
    if not isinstance(c, Mapping):
        raise ValueError(f"{where} must be a mapping with K and T_world_cam; got {type(c).__name__}")
    if "camera_matrix" in c or "k" in c or ("K" in c and np.asarray(c["K"], dtype=object).ndim == 1):
        # OpenCV / ROS intrinsics put pixel centres at integers; ARGUS at +0.5 (CONVENTIONS.md)
        K = _matrix(c.get("camera_matrix", c.get("k", c.get("K"))), (3, 3), f"{where}.K")
        K[0, 2] += 0.5
        K[1, 2] += 0.5
    elif "K" in c:
        K = _matrix(c["K"], (3, 3), f"{where}.K")
    else:
        raise ValueError(f"{where} must give K (3x3), camera_matrix (OpenCV) or K/k (ROS camera_info, 9 numbers)")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        raise ValueError(f"{where}.K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0; got {K.tolist()}")
    dist = c.get("distortion_coefficients", c.get("D", c.get("d")))
    if dist is not None and not c.get("rectified", False):
        d = np.asarray(dist["data"] if isinstance(dist, Mapping) else dist, dtype=np.float64)
        if d.size and np.abs(d).max() > 0:
            raise ValueError(f"{where} has lens distortion {d.tolist()}; ARGUS takes pinhole images: rectify them "
                             "first (then set rectified: true) or recalibrate without distortion")
    if "image_size" in c:
        hw = tuple(int(v) for v in c["image_size"])
    elif "image_height" in c and "image_width" in c:
        hw = (int(c["image_height"]), int(c["image_width"]))
    elif "height" in c and "width" in c:
        hw = (int(c["height"]), int(c["width"]))
    else:
        raise ValueError(f"{where} must give image_size [H, W] (or image_height/image_width, or height/width)")
    if len(hw) != 2 or min(hw) <= 0:
        raise ValueError(f"{where}.image_size must be two positive integers [H, W]; got {list(hw)}")
    if "T_world_cam" in c:
        T = _matrix(c["T_world_cam"], (4, 4), f"{where}.T_world_cam")
    elif "translation" in c and "quaternion_xyzw" in c:
        T = np.eye(4)
        T[:3, :3] = _quat_xyzw_to_R(c["quaternion_xyzw"], where)
        T[:3, 3] = _matrix(c["translation"], (1, 3), f"{where}.translation")[0]
    else:
        raise ValueError(f"{where} must give T_world_cam (4x4) or translation + quaternion_xyzw (camera-to-world)")
    R = T[:3, :3]
    if not (np.allclose(T[3], [0, 0, 0, 1], atol=1e-6) and np.allclose(R @ R.T, np.eye(3), atol=1e-4)
            and abs(np.linalg.det(R) - 1) < 1e-4):
        raise ValueError(f"{where}.T_world_cam must be rigid (orthonormal rotation, det +1, last row 0 0 0 1); got {T.tolist()}")
    return CameraCalibration(K=K, T_world_cam=T, image_size=hw)


def load_calibration_file(path: str | Path) -> tuple[str, dict[str, CameraCalibration]]:
    """``(frame, {camera: CameraCalibration})`` from a calibration YAML/JSON file (see the module doc)."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"file must be a calibration YAML; got {str(p)!r} (not found)")
    try:
        d = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"file {p} is not valid YAML: {str(e).splitlines()[0]}") from None
    if not isinstance(d, Mapping) or not isinstance(d.get("cameras"), Mapping) or not d["cameras"]:
        raise ValueError(f"file {p} must hold 'frame' and a non-empty 'cameras' mapping")
    frame = d.get("frame")
    if not isinstance(frame, str) or not frame:
        raise ValueError(f"file {p} must name the world frame of the extrinsics ('frame: robot_base')")
    return frame, {str(k): _camera(str(k), v) for k, v in d["cameras"].items()}


def rescale_K(K: np.ndarray, from_hw: Sequence[int], to_hw: Sequence[int], name: str = "K") -> np.ndarray:
    """``K`` for images resized from ``from_hw`` to ``to_hw``; only a pure rescale (same aspect) is accepted."""
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    if abs(sx - sy) > 1e-3 * max(sx, sy):
        raise ValueError(f"{name}: the dataset's images ({to_hw[0]}x{to_hw[1]}) are not a pure rescale of the "
                         f"calibration's ({from_hw[0]}x{from_hw[1]}); crop or pad changed them, recalibrate")
    return np.diag([sx, sy, 1.0]) @ K


def import_calibration(root: str | Path, out: str | Path, file: str | Path, repo_id: str | None = None):
    """A copy of the dataset at ``root`` in ``out`` with per-frame calibration from ``file``; returns it."""
    from lerobot.datasets.dataset_tools import add_features
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, out = Path(root), Path(out)
    if out.exists():
        raise ValueError(f"out must be a new folder; got {str(out)!r}, which exists")
    if not (root / "meta" / "info.json").exists():
        raise ValueError(f"root must be a LeRobot dataset; got {str(root)!r} (no meta/info.json)")
    frame, cams = load_calibration_file(file)
    ds = LeRobotDataset(repo_id or "argus/uncalibrated", root=root)
    feats = ds.meta.features
    have = cameras_in(feats)
    unknown = sorted(set(cams) - set(have))
    if unknown:
        raise ValueError(f"file names cameras {unknown} that the dataset does not have (it has {have})")
    already = sorted(k for c in cams for k in calibration_keys(c) if k in feats)
    if already:
        raise ValueError(f"the dataset already has {already}; remove them first (lerobot's remove_feature)")
    n = ds.num_frames
    new: dict[str, tuple[np.ndarray, dict]] = {}
    for c, cal in cams.items():
        h, w = feats[image_key(c)]["shape"][:2]
        K = rescale_K(cal["K"], cal["image_size"], (h, w), f"cameras.{c}.K")
        new[K_key(c)] = (np.tile(K.astype(np.float32).reshape(1, 9), (n, 1)), K_feature())
        new[T_key(c)] = (np.tile(cal["T_world_cam"].astype(np.float32).reshape(1, 16), (n, 1)), T_feature(frame))
    try:
        return add_features(ds, new, output_dir=out, repo_id=repo_id or f"{ds.repo_id}_calibrated")
    except Exception:
        shutil.rmtree(out, ignore_errors=True)  # nothing half-written is left behind
        raise


def reprojection_check(root: str | Path, out: str | Path, frames: int = 3) -> list[Path]:
    """PNG per (frame, camera): its image with the other cameras' depth points projected onto it."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from PIL import Image

    from argus.geometry import invert_rigid, project_points, transform_points, unproject_depth

    ds = LeRobotDataset("argus/check", root=Path(root), depth_output_unit="m")
    cams = cameras_in(ds.meta.features)
    need = [k for c in cams for k in (depth_key(c), *calibration_keys(c))
            if k not in ds.meta.features]
    if need or len(cams) < 2:
        raise ValueError(f"root must be a dataset with >= 2 cameras with depth and calibration; lacks {need or cams}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for i in np.linspace(0, ds.num_frames - 1, max(1, int(frames))).round().astype(int):
        item = ds[int(i)]
        for c in cams:
            img = (item[image_key(c)].permute(1, 2, 0).numpy() * 255).astype(np.uint8).copy()
            H, W = img.shape[:2]
            K_c = item[K_key(c)].reshape(3, 3)
            T_cw = invert_rigid(item[T_key(c)].reshape(4, 4))
            for o in cams:
                if o == c:
                    continue
                d = item[depth_key(o)].reshape(H, W)
                pts = unproject_depth(d, item[K_key(o)].reshape(3, 3)).reshape(-1, 3)[d.flatten() > 0]
                world = transform_points(item[T_key(o)].reshape(4, 4), pts)
                uv, z = project_points(transform_points(T_cw, world), K_c)
                ok = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
                if not bool(ok.any()):  # camera o sees nothing camera c sees
                    continue
                u, v = uv[ok, 0].long().numpy(), uv[ok, 1].long().numpy()
                t = ((z[ok] - z[ok].min()) / (z[ok].max() - z[ok].min() + 1e-9)).numpy()
                img[v[::3], u[::3]] = np.stack([255 * t, 255 * (1 - t), np.full_like(t, 255)], -1)[::3].astype(np.uint8)
            p = out / f"frame{int(i):06d}_{c}.png"
            Image.fromarray(img).resize((W * 4, H * 4), Image.NEAREST).save(p)
            written.append(p)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    usage = ("usage: python -m argus.calibration import root=<dataset> out=<new dataset> file=<cameras.yaml>\n"
             "       python -m argus.calibration check root=<dataset> out=<dir> [frames=3]")
    if wants_help(args):
        print(usage)
        return 0
    if not args or args[0] not in ("import", "check"):
        print(f"error: the first argument must be import or check; got {args[0] if args else 'nothing'!r} "
              "(python -m argus.calibration help)", file=sys.stderr)
        return 2
    def body() -> None:
        need = ("root", "out", "file") if args[0] == "import" else ("root", "out")
        kv = parse_kv(args[1:], ("root", "out", "file", "frames", "repo_id"), need, f"python -m argus.calibration {args[0]} ...")
        if args[0] == "import":
            ds = import_calibration(kv["root"], kv["out"], kv["file"], kv.get("repo_id"))
            print(f"wrote {ds.root} ({ds.num_frames} frames, calibration of {len(load_calibration_file(kv['file'])[1])} camera(s))")
        else:
            for p in reprojection_check(kv["root"], kv["out"], to_int("frames", kv.get("frames", 3), minimum=1)):
                print(p)

    return run(body)

if __name__ == "__main__":
    sys.exit(main())
