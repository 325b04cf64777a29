"""Calibration import: an exact round trip through LeRobot's add_features, the accepted file formats,
rescaled intrinsics, one-line refusals that leave nothing behind, and the reprojection pictures."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from argus.calibration import _quat_xyzw_to_R, load_calibration_file, main, rescale_K


def _write(path, cams, frame="robot_base"):
    path.write_text(yaml.safe_dump({"frame": frame, "cameras": cams}))
    return path


@pytest.fixture(scope="module")
def stripped(bench_dataset_root, tmp_path_factory):
    """The benchmark fixture without its camera.* features, and the calibration it had."""
    from lerobot.datasets.dataset_tools import remove_feature
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("x", root=bench_dataset_root)
    cal = {c: {"K": np.asarray(ds[0][f"camera.{c}.K"], np.float64).reshape(3, 3).tolist(),
               "T_world_cam": np.asarray(ds[0][f"camera.{c}.T_world_cam"], np.float64).reshape(4, 4).tolist(),
               "image_size": list(ds.meta.features[f"observation.images.{c}"]["shape"][:2])} for c in ("cam0", "cam1")}
    out = tmp_path_factory.mktemp("calib") / "stripped"
    remove_feature(ds, [f"camera.{c}.{k}" for c in ("cam0", "cam1") for k in ("K", "T_world_cam")], output_dir=out, repo_id="x_stripped")
    return out, cal, ds


def test_round_trip_is_exact(stripped, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, cal, orig = stripped
    assert "camera.cam0.K" not in LeRobotDataset("y", root=root).meta.features
    f = _write(tmp_path / "cams.yaml", cal)
    assert main(["import", f"root={root}", f"out={tmp_path / 'new'}", f"file={f}"]) == 0
    new = LeRobotDataset("z", root=tmp_path / "new")
    assert new.num_frames == orig.num_frames
    for i in (0, new.num_frames // 2, new.num_frames - 1):
        for c in ("cam0", "cam1"):
            for k in ("K", "T_world_cam"):
                np.testing.assert_array_equal(np.asarray(new[i][f"camera.{c}.{k}"]), np.asarray(orig[i][f"camera.{c}.{k}"]))
    info = new.meta.features["camera.cam0.T_world_cam"]
    assert info["shape"] in ((16,), [16]) and "robot_base" in str(info.get("info"))


def test_formats_agree_and_intrinsics_rescale(tmp_path):
    K = [[120.0, 0, 64.0], [0, 120.0, 48.0], [0, 0, 1]]
    q = [0.1, -0.2, 0.3, 0.9]
    q = (np.asarray(q) / np.linalg.norm(q)).tolist()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _quat_xyzw_to_R(q, "q"), [0.5, -0.2, 0.8]
    native = {"K": K, "T_world_cam": T.tolist(), "image_size": [96, 128]}
    opencv = {"camera_matrix": {"rows": 3, "cols": 3, "data": sum(K, [])}, "image_width": 128, "image_height": 96,
              "translation": [0.5, -0.2, 0.8], "quaternion_xyzw": q}
    ros = {"k": sum(K, []), "width": 128, "height": 96, "T_world_cam": T.tolist()}
    _, a = load_calibration_file(_write(tmp_path / "a.yaml", {"cam0": native}))
    _, b = load_calibration_file(_write(tmp_path / "b.yaml", {"cam0": opencv}))
    _, c = load_calibration_file(_write(tmp_path / "c.yaml", {"cam0": ros}))
    for x in (b, c):  # OpenCV / ROS centres at integers: +0.5 in ARGUS's convention
        np.testing.assert_allclose(x["cam0"]["K"], np.asarray(a["cam0"]["K"]) + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]])
        np.testing.assert_allclose(x["cam0"]["T_world_cam"], a["cam0"]["T_world_cam"], atol=1e-12)
        assert x["cam0"]["image_size"] == (96, 128)
    # half the resolution: focal lengths and principal point (centres at +0.5) halve
    np.testing.assert_allclose(rescale_K(np.asarray(K), (96, 128), (48, 64)), [[60, 0, 32], [0, 60, 24], [0, 0, 1]])
    with pytest.raises(ValueError, match="not a pure rescale"):
        rescale_K(np.asarray(K), (96, 128), (64, 64))


@pytest.mark.parametrize("bad, message", [
    ({"cam7": "ok"}, "does not have"),
    ({"cam0": {"T_world_cam": np.diag([2.0, 1, 1, 1]).tolist()}}, "must be rigid"),
    ({"cam0": {"T_world_cam": [[float("nan")] * 4] * 4}}, "must be finite"),
    ({"cam0": {"K": [[-5.0, 0, 16], [0, 5.0, 16], [0, 0, 1]]}}, "fx, fy > 0"),
    ({"cam0": {"image_size": [32, 48]}}, "not a pure rescale"),
    ({"cam0": {"distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.1, 0, 0, 0, 0]}}}, "lens distortion"),
])
def test_bad_files_are_refused_in_one_line_and_write_nothing(stripped, tmp_path, capsys, bad, message):
    root, cal, _ = stripped
    cams = {k: dict(v) for k, v in cal.items()}
    for cam, change in bad.items():
        cams[cam] = cal["cam0"] | change if isinstance(change, dict) else dict(cal["cam0"])
    f = _write(tmp_path / "bad.yaml", cams)
    out = tmp_path / "out"
    assert main(["import", f"root={root}", f"out={out}", f"file={f}"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and not out.exists()


def test_existing_output_and_usage(stripped, tmp_path, capsys):
    root, cal, _ = stripped
    f = _write(tmp_path / "cams.yaml", cal)
    (tmp_path / "exists").mkdir()
    assert main(["import", f"root={root}", f"out={tmp_path / 'exists'}", f"file={f}"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["import", f"root={root}"]) == 2 and main([]) == 2


def test_reprojection_check_pictures(bench_dataset_root, tmp_path):
    from PIL import Image

    assert main(["check", f"root={bench_dataset_root}", f"out={tmp_path / 'check'}", "frames=2"]) == 0
    pngs = sorted((tmp_path / "check").glob("*.png"))
    assert len(pngs) == 4 and Image.open(pngs[0]).size == (32 * 4, 32 * 4)
