"""Calibration for LeRobot datasets recorded without it, and a check of a dataset's calibration.

usage: python -m argus.calibration import root=<dataset> out=<new dataset> file=<cameras.yaml> [repo_id=...]
       python -m argus.calibration check root=<dataset> out=<dir> [frames=3] [tol_mm=10] [center=x,y,z]
       python -m argus.calibration help

subcommands:
  import   copy the dataset at root to out with camera.<cam>.K (9,) and camera.<cam>.T_world_cam (16,) on every
           frame, from file (LeRobot's add_features; the conventions go into info.json with the features)
  check    project every camera's depth into every other camera with the dataset's calibration, on a few frames:
           PNGs (the points over the image, coloured by depth), and the figures printed and written to
           out/check.json and out/check.md, with a verdict per camera
  help     this text (also -h, --help)

options (key=value):
  root=      import: the dataset to calibrate; check: a dataset with depth and calibration for >= 2 cameras
  out=       import: the new dataset's folder (must not exist); check: the folder for the PNGs, check.json, check.md
  file=      import: the calibration file (YAML or JSON, below), one entry per camera of the dataset, no more, no fewer
  repo_id=   import: the repo id of the new dataset [default: <root's repo id>_calibrated]
  frames=    check: how many frames, evenly spaced over the dataset [default: 3]
  tol_mm=    check: the most median |depth disagreement| (mm) a camera pair may have to pass [default: 10]
  center=    check: the workspace centre x,y,z (world, metres) [default: the median of all cameras' depth points]

calibration file (import's file=):
  frame: robot_base          the name of the world frame of the extrinsics (stored in info.json)
  cameras:                   one entry per camera, named as in the dataset's observation.images.<cam>
    cam0:
      K: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]        3x3 pinhole intrinsics, pixels of image_size, pixel
                                                       centres at integer + 0.5 (pixel (0, 0) covers [0, 1)^2)
      T_world_cam: [[r00, r01, r02, x], [r10, r11, r12, y], [r20, r21, r22, z], [0, 0, 0, 1]]
                                                       4x4 camera-to-world, row-major, rigid; (x, y, z) is the
                                                       camera centre in the world
      image_size: [H, W]                               the image size K is for
  frames and units: world = the robot base frame, metres, z up; camera = OpenCV axes (x right, y down,
  z forward). K is rescaled to the dataset's image size when that is a pure rescale (same aspect).
  Alternatives per camera: K as OpenCV's calibration YAML (camera_matrix: {rows, cols, data} or 3x3,
  image_width, image_height) or ROS camera_info (K or k: 9 numbers, width, height), whose integer pixel
  centres are shifted by +0.5; T_world_cam as translation: [x, y, z] + quaternion_xyzw: [x, y, z, w]
  (camera-to-world). Lens distortion (distortion_coefficients / D) must be zero or the images declared
  rectified: true (ARGUS takes pinhole images).

check figures (per camera pair, "from" camera's valid depth points moved into the "to" camera):
  inside       the fraction of them in front of "to" and inside its image (what the PNG of "to" shows)
  compared     how many of those land where "to" has depth (bilinear, all four neighbours valid)
  |dz| mm      the median |z in "to" - "to"'s depth there|: a right calibration gives about 0 (occlusion
               and depth noise aside); dz > 0: the points land behind "to"'s surface
  per camera: image size, fx, fy, cx, cy, field of view, camera centre in the world, distance to the
  workspace centre and the angle between the optical axis and the direction to it. A camera passes when
  every pair it is in with >= 20 compared points has median |dz| <= tol_mm; with no such pair it cannot be
  judged (no overlap, or no depth where the others' points land).

example:
  cat > cameras.yaml <<EOF
  frame: robot_base
  cameras:
    front: {K: [[600, 0, 320], [0, 600, 240], [0, 0, 1]], image_size: [480, 640],
            T_world_cam: [[1, 0, 0, 0.5], [0, -1, 0, 0], [0, 0, -1, 1.2], [0, 0, 0, 1]]}
    side:  {camera_matrix: {rows: 3, cols: 3, data: [600, 0, 319.5, 0, 600, 239.5, 0, 0, 1]},
            image_width: 640, image_height: 480,
            translation: [0.5, -0.8, 0.6], quaternion_xyzw: [-0.7071068, 0, 0, 0.7071068]}
  EOF
  python -m argus.calibration import root=data/recorded out=data/recorded_calibrated file=cameras.yaml
  python -m argus.calibration check root=data/recorded_calibrated out=outputs/calib_check frames=5

Bad input (an argument, the file, a camera entry, a dataset that does not match) exits with code 2 and one
error: line naming it and the fix, and writes nothing.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from argus.cli import parse_typed, run_tool, to_list
from argus.geometry import invert_rigid, project_points, transform_points, unproject_depth
from argus.schema import K_feature, K_key, T_feature, T_key, calibration_keys, cameras_in, depth_key, image_key

__all__ = ["CameraCalibration", "calibration_figures", "check_cameras", "figures_markdown", "import_calibration",
           "load_calibration_file", "main", "parse_args", "reprojection_check", "rescale_K"]

class CameraCalibration(dict):
    """``{"K": [3, 3], "T_world_cam": [4, 4], "image_size": (H, W)}`` for one camera (numpy float64)."""


def _matrix(x: Any, shape: tuple[int, int], what: str) -> np.ndarray:
    if isinstance(x, Mapping) and "data" in x:  # OpenCV FileStorage style {rows, cols, data}
        x = x["data"]
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {shape[0]}x{shape[1]} numbers; got {x!r}") from None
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
        raw = c["image_size"]
    elif "image_height" in c and "image_width" in c:
        raw = (c["image_height"], c["image_width"])
    elif "height" in c and "width" in c:
        raw = (c["height"], c["width"])
    else:
        raise ValueError(f"{where} must give image_size [H, W] (or image_height/image_width, or height/width)")
    try:
        hw = tuple(int(v) for v in raw)
    except (TypeError, ValueError):
        raise ValueError(f"{where}.image_size must be two positive integers [H, W]; got {raw!r}") from None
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
    try:
        return frame, {str(k): _camera(str(k), v) for k, v in d["cameras"].items()}
    except ValueError as e:
        raise ValueError(f"file {p}: {e}") from None


def rescale_K(K: np.ndarray, from_hw: Sequence[int], to_hw: Sequence[int], name: str = "K") -> np.ndarray:
    """``K`` for images resized from ``from_hw`` to ``to_hw``; only a pure rescale (same aspect) is accepted."""
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    if abs(sx - sy) > 1e-3 * max(sx, sy):
        raise ValueError(f"{name}: the dataset's images ({to_hw[0]}x{to_hw[1]}) are not a pure rescale of the "
                         f"calibration's ({from_hw[0]}x{from_hw[1]}); crop or pad changed them, recalibrate")
    return np.diag([sx, sy, 1.0]) @ K


def check_cameras(file: str | Path, cams: Mapping[str, Any], have: Sequence[str]) -> None:
    """ValueError unless ``file``'s camera entries ``cams`` are exactly the dataset's cameras ``have``: a camera
    without calibration could not be used, and an entry for no camera is a misnamed one."""
    lacks, extra = sorted(set(have) - set(cams)), sorted(set(cams) - set(have))
    if lacks or extra:
        what = "; ".join(x for x in (lacks and f"it lacks an entry for {lacks}",
                                     extra and f"it names {extra}, which the dataset does not have") if x)
        raise ValueError(f"file {file} must describe every camera of the dataset and no other: {what} (the file has "
                         f"{sorted(cams)}, the dataset has {sorted(have)}); add or rename the entries under cameras:")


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
    check_cameras(file, cams, have)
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


def _project(depth_o: Tensor, K_o: Tensor, T_o: Tensor, depth_c: Tensor, K_c: Tensor, T_c: Tensor) -> dict[str, Tensor]:
    """Camera o's depth points moved into camera c with the calibration, over F frames.

    depth ``[F, Ho, Wo]`` (m, 0 / non-finite: none), K ``[F, 3, 3]``, T_world_cam ``[F, 4, 4]``. Returns (N = Ho * Wo)
    ``uv [F, N, 2]`` and ``z [F, N]`` in c, ``valid [F, N]`` (o has depth), ``inside [F, N]`` (valid, in front
    of c and in its image), ``compared [F, N]`` (inside where c has depth at all four bilinear neighbours) and
    ``dz [F, N]`` (z minus c's bilinearly sampled depth, m; 0 where not compared)."""
    H, W = depth_c.shape[-2:]
    d = depth_o.flatten(1)
    valid = torch.isfinite(d) & (d > 0)
    pts = unproject_depth(torch.nan_to_num(depth_o, nan=0.0, posinf=0.0, neginf=0.0), K_o).flatten(1, 2)
    to_c = invert_rigid(T_c) @ T_o
    uv, z = project_points(transform_points(to_c, pts), K_c)
    inside = valid & (z > 0) & (uv[..., 0] >= 0) & (uv[..., 0] < W) & (uv[..., 1] >= 0) & (uv[..., 1] < H)
    has_c = torch.isfinite(depth_c) & (depth_c > 0)
    grid = (2 * uv / uv.new_tensor([W, H]) - 1)[:, :, None]  # pixel centres at +0.5: align_corners=False
    both = torch.stack([torch.where(has_c, depth_c, 0.0), has_c.to(depth_c.dtype)], 1)  # [F, 2, H, W]
    dc, cover = F.grid_sample(both, grid.to(both.dtype), align_corners=False)[..., 0].unbind(1)  # [F, N] each
    compared = inside & (cover > 1 - 1e-5)
    return dict(uv=uv, z=z, valid=valid, inside=inside, compared=compared, dz=torch.where(compared, z - dc, 0.0))


def _median(x: Tensor) -> float | None:
    return float(x.median()) if x.numel() else None


def calibration_figures(depth: Mapping[str, Tensor], K: Mapping[str, Tensor], T_world_cam: Mapping[str, Tensor],
                        tol_mm: float = 10.0, center: Sequence[float] | None = None, min_compared: int = 20,
                        frames: Sequence[int] | None = None) -> dict[str, Any]:
    """The numbers of ``check`` (JSON-ready), per camera ``<cam>`` of the dicts: depth ``[F, H, W]`` (m),
    K ``[F, 3, 3]``, T_world_cam ``[F, 4, 4]`` for the same F frames (``frames``: their indices, for the record).

    Pairs (every ordered pair ``from`` -> ``to``, pooled over the frames): ``points`` (valid depth in ``from``),
    ``inside`` (fraction of them in front of ``to`` and in its image), ``compared`` (count landing where ``to`` has
    depth), ``median_abs_dz_mm`` / ``median_dz_mm`` / ``within_tol`` (over the compared ones; None when none).
    Cameras (first frame): image size, fx, fy, cx, cy, field of view, centre, distance to the workspace centre
    (``center``, else the median of every camera's depth points in the world) and the optical axis's angle to it.
    A camera's verdict: ok when every pair it is in with >= ``min_compared`` compared points has
    median |dz| <= ``tol_mm``, failed when one has more, None (cannot judge) when it is in no such pair."""
    cams = sorted(depth)
    if len(cams) < 2 or sorted(K) != cams or sorted(T_world_cam) != cams:
        raise ValueError(f"depth, K and T_world_cam must hold the same >= 2 cameras; got {cams}, {sorted(K)}, "
                         f"{sorted(T_world_cam)}")
    if not (math.isfinite(tol_mm) and tol_mm > 0):
        raise ValueError(f"tol_mm must be a positive number of millimetres; got {tol_mm}")
    dt = torch.float64
    D = {c: depth[c].to(dt) for c in cams}
    Ks = {c: K[c].to(dt).reshape(-1, 3, 3) for c in cams}
    Ts = {c: T_world_cam[c].to(dt).reshape(-1, 4, 4) for c in cams}
    n = {c: (D[c].shape[0], Ks[c].shape[0], Ts[c].shape[0]) for c in cams}
    if len({x for v in n.values() for x in v}) != 1 or any(D[c].ndim != 3 for c in cams):
        raise ValueError(f"depth [F, H, W], K [F, 3, 3] and T_world_cam [F, 4, 4] must have the same F for every "
                         f"camera; got (F of depth, K, T) {n}")
    frames = list(frames) if frames is not None else list(range(D[cams[0]].shape[0]))
    if center is None:
        world = []
        for c in cams:
            has = (torch.isfinite(D[c]) & (D[c] > 0)).flatten(1)
            world.append(transform_points(Ts[c], unproject_depth(torch.nan_to_num(D[c]), Ks[c]).flatten(1, 2))[has])
        world = torch.cat(world)
        if not world.numel():
            raise ValueError("the depth of every camera is empty on the checked frames; give center=x,y,z")
        ctr, ctr_from = world.median(0).values, "median of all cameras' depth points"
    else:
        ctr, ctr_from = torch.as_tensor(center, dtype=dt).reshape(3), "given"
        if not bool(torch.isfinite(ctr).all()):
            raise ValueError(f"center must be finite x,y,z (world frame, metres); got {list(center)}")
    cameras = {}
    for c in cams:
        Kc, Tc = Ks[c][0], Ts[c][0]
        (H, W), ctr_dir = D[c].shape[-2:], ctr - Tc[:3, 3]
        dist = float(ctr_dir.norm())
        cosang = float(ctr_dir @ Tc[:3, 2]) / max(dist, 1e-12)
        cameras[c] = dict(
            image_size=[H, W], fx=float(Kc[0, 0]), fy=float(Kc[1, 1]), cx=float(Kc[0, 2]), cy=float(Kc[1, 2]),
            fov_deg=[math.degrees(2 * math.atan(W / 2 / float(Kc[0, 0]))),
                     math.degrees(2 * math.atan(H / 2 / float(Kc[1, 1])))],
            center_world_m=Tc[:3, 3].tolist(), distance_to_center_m=dist,
            axis_to_center_deg=math.degrees(math.acos(max(-1.0, min(1.0, cosang)))),
            calibration_varies=bool((Ts[c] - Tc).abs().max() > 1e-6 or (Ks[c] - Kc).abs().max() > 1e-6))
    pairs = []
    for o in cams:
        for c in cams:
            if o == c:
                continue
            r = _project(D[o], Ks[o], Ts[o], D[c], Ks[c], Ts[c])
            dz = r["dz"][r["compared"]] * 1e3
            pts = int(r["valid"].sum())
            pairs.append({
                "from": o, "to": c, "points": pts, "inside": float(r["inside"].sum()) / max(pts, 1),
                "compared": int(r["compared"].sum()), "median_abs_dz_mm": _median(dz.abs()), "median_dz_mm": _median(dz),
                "within_tol": float((dz.abs() <= tol_mm).double().mean()) if dz.numel() else None,
                "per_frame": [{"frame": int(f), "inside": float(r["inside"][k].sum()) / max(int(r["valid"][k].sum()), 1),
                               "median_abs_dz_mm": _median(r["dz"][k][r["compared"][k]].abs() * 1e3)}
                              for k, f in enumerate(frames)]})
    verdicts = {}
    for c in cams:
        judged = [p for p in pairs if c in (p["from"], p["to"]) and p["compared"] >= min_compared]
        bad = [p for p in judged if p["median_abs_dz_mm"] > tol_mm]
        worst = max(judged, key=lambda p: p["median_abs_dz_mm"], default=None)
        if worst is None:
            ok, line = None, (f"{c}: cannot judge: no pair with another camera has >= {min_compared} points that land "
                              "where the other has depth (no overlap, or a calibration far off)")
        else:
            ok = not bad
            names = ", ".join(f"{p['from']}->{p['to']} {p['median_abs_dz_mm']:.1f} mm" for p in (bad or [worst]))
            line = (f"{c}: {'ok' if ok else 'FAILED'}: median |dz| {'' if ok else 'over the tolerance: '}{names}"
                    f"{' (worst pair)' if ok else ''}; threshold tol_mm={tol_mm:g} on each pair with >= "
                    f"{min_compared} compared points")
        verdicts[c] = {"ok": ok, "line": line}
    return {"frames": [int(f) for f in frames], "tol_mm": float(tol_mm), "min_compared": int(min_compared),
            "workspace_center_m": ctr.tolist(), "workspace_center_from": ctr_from, "cameras": cameras, "pairs": pairs,
            "verdicts": verdicts}


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def figures_markdown(fig: Mapping[str, Any], title: str = "calibration check") -> str:
    """The figures of :func:`calibration_figures` as Markdown (what ``check`` prints and writes to check.md)."""
    c0 = ", ".join(f"{v:.3f}" for v in fig["workspace_center_m"])
    lines = [f"# {title}", "", f"frames {fig['frames']}; workspace centre ({c0}) m ({fig['workspace_center_from']})", "",
             f"## cameras (frame {fig['frames'][0]})", "",
             "| camera | H x W | fx | fy | cx | cy | fov x, y (deg) | centre in world (m) | to workspace centre (m) "
             "| axis to centre (deg) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for c, v in fig["cameras"].items():
        xyz = ", ".join(f"{a:.3f}" for a in v["center_world_m"])
        lines.append(f"| {c} | {v['image_size'][0]} x {v['image_size'][1]} | {v['fx']:.2f} | {v['fy']:.2f} | "
                     f"{v['cx']:.2f} | {v['cy']:.2f} | {v['fov_deg'][0]:.1f}, {v['fov_deg'][1]:.1f} | ({xyz}) | "
                     f"{v['distance_to_center_m']:.3f} | {v['axis_to_center_deg']:.1f} |")
    varies = [c for c, v in fig["cameras"].items() if v["calibration_varies"]]
    if varies:
        lines += ["", f"the calibration of {varies} varies over the frames: the table shows the first; the pairs "
                      "below use each frame's (check.json: per frame)"]
    lines += ["", "## pairs: the depth points of `from` moved into `to` (pooled over the frames)", "",
              "| from | to | points | inside `to` | compared | median abs dz (mm) | median dz (mm) | within tol |",
              "|---|---|---|---|---|---|---|---|"]
    for p in fig["pairs"]:
        lines.append(f"| {p['from']} | {p['to']} | {p['points']} | {p['inside']:.3f} | {p['compared']} | "
                     f"{_num(p['median_abs_dz_mm'], '.2f')} | {_num(p['median_dz_mm'], '+.2f')} | "
                     f"{_num(p['within_tol'], '.3f')} |")
    lines += ["", f"## verdict (tol_mm={fig['tol_mm']:g})", ""] + [f"- {v['line']}" for v in fig["verdicts"].values()]
    return "\n".join(lines) + "\n"


def reprojection_check(root: str | Path, out: str | Path, frames: int = 3, tol_mm: float = 10.0,
                       center: Sequence[float] | None = None) -> tuple[list[Path], dict[str, Any]]:
    """PNG per (frame, camera): its image with the other cameras' depth points projected onto it (coloured by
    depth); and :func:`calibration_figures` of the same frames, written to ``out``/check.json and check.md.
    Returns (the PNGs, the figures)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from PIL import Image

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise ValueError(f"root must be a LeRobot dataset; got {str(root)!r} (no meta/info.json)")
    ds = LeRobotDataset("argus/check", root=root, depth_output_unit="m")
    cams = cameras_in(ds.meta.features)
    need = [k for c in cams for k in (depth_key(c), *calibration_keys(c)) if k not in ds.meta.features]
    if need or len(cams) < 2:
        raise ValueError(f"root must be a dataset with >= 2 cameras, each with depth and calibration; {root} has "
                         f"cameras {cams}" + (f" and lacks {need}" if need else "")
                         + " (calibration: python -m argus.calibration import ...)")
    idx = [int(i) for i in np.unique(np.linspace(0, ds.num_frames - 1, max(1, int(frames))).round().astype(int))]
    items = [ds[i] for i in idx]
    img = {c: torch.stack([it[image_key(c)] for it in items]) for c in cams}  # [F, 3, H, W]
    depth = {c: torch.stack([it[depth_key(c)].reshape(img[c].shape[-2:]) for it in items]) for c in cams}
    K = {c: torch.stack([it[K_key(c)].reshape(3, 3) for it in items]) for c in cams}
    T = {c: torch.stack([it[T_key(c)].reshape(4, 4) for it in items]) for c in cams}
    fig = calibration_figures(depth, K, T, tol_mm, center, frames=idx)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for k, i in enumerate(idx):
        for c in cams:
            pic = (img[c][k].permute(1, 2, 0).numpy() * 255).astype(np.uint8).copy()
            H, W = pic.shape[:2]
            for o in cams:
                if o == c:
                    continue
                r = _project(depth[o][k:k + 1], K[o][k:k + 1], T[o][k:k + 1], depth[c][k:k + 1], K[c][k:k + 1], T[c][k:k + 1])
                ok = r["inside"][0]
                if not bool(ok.any()):  # camera o sees nothing camera c sees
                    continue
                u, v, z = r["uv"][0, ok, 0].long().numpy(), r["uv"][0, ok, 1].long().numpy(), r["z"][0, ok]
                t = ((z - z.min()) / (z.max() - z.min() + 1e-9)).numpy()
                pic[v[::3], u[::3]] = np.stack([255 * t, 255 * (1 - t), np.full_like(t, 255)], -1)[::3].astype(np.uint8)
            p = out / f"frame{i:06d}_{c}.png"
            Image.fromarray(pic).resize((W * 4, H * 4), Image.NEAREST).save(p)
            written.append(p)
    (out / "check.json").write_text(json.dumps({"root": str(root), **fig}, indent=1))
    (out / "check.md").write_text(figures_markdown(fig, f"calibration check of {root}"))
    return written, fig


COMMANDS = {
    "import": ({"root": str, "out": str, "file": str, "repo_id": str}, ("root", "out", "file")),
    "check": ({"root": str, "out": str, "frames": 3, "tol_mm": 10.0, "center": str}, ("root", "out")),
}
"""Subcommand -> (its options for :func:`parse_typed`, the required ones)."""


def parse_args(argv: Sequence[str]) -> tuple[str, dict[str, Any]]:
    """``(subcommand, typed options)``; ValueError for an unknown subcommand or a bad option."""
    args = list(argv)
    if not args or args[0] not in COMMANDS:
        raise ValueError(f"the first argument must be import or check; got {args[0] if args else 'nothing'!r} "
                         "(python -m argus.calibration help)")
    options, required = COMMANDS[args[0]]
    kv = parse_typed(args[1:], options, required, f"python -m argus.calibration {args[0]} "
                     + " ".join(f"{k}=..." for k in required) + "; all options: python -m argus.calibration help",
                     minimum={"frames": 1} if args[0] == "check" else None)
    if kv.get("center") is not None:
        xyz = to_list("center", kv["center"], float)
        if len(xyz) != 3:
            raise ValueError(f"center must be x,y,z (world frame, metres), e.g. center=0.5,0,0.1; got {kv['center']!r}")
        kv["center"] = xyz
    return args[0], kv


def main(argv: Sequence[str] | None = None) -> int:
    def body(parsed: tuple[str, dict[str, Any]]) -> None:
        cmd, kv = parsed
        if cmd == "import":
            ds = import_calibration(kv["root"], kv["out"], kv["file"], kv["repo_id"])
            print(f"wrote {ds.root} ({ds.num_frames} frames, calibration of {len(cameras_in(ds.meta.features))} camera(s))")
        else:
            pngs, fig = reprojection_check(kv["root"], kv["out"], kv["frames"], kv["tol_mm"], kv["center"])
            print(figures_markdown(fig, f"calibration check of {kv['root']}"))
            print(f"wrote {len(pngs)} PNGs, check.json and check.md to {kv['out']}")

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
