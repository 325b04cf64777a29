"""Calibration import: an exact round trip through LeRobot's add_features, the accepted file formats,
rescaled intrinsics, one-line refusals that leave nothing behind (a file for only some cameras too), the full
help, and the check: its pictures and its figures (closed form on a plane; right and wrong calibrations)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from argus.calibration import (
    _quat_xyzw_to_R, calibration_figures, figures_markdown, load_calibration_file, main, rescale_K,
)
REPO = Path(__file__).resolve().parents[2]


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


def test_help_lists_subcommands_options_the_file_format_and_a_valid_example(tmp_path, capsys):
    for flag in (["--help"], ["help"], ["check", "-h"]):
        assert main(flag) == 0
        out = capsys.readouterr().out
        for word in ("import ", "check ", "root=", "out=", "file=", "repo_id=", "frames=", "tol_mm=", "center=",
                     "frame: robot_base", "cameras:", "K: [[fx, 0, cx]", "T_world_cam:", "row-major", "image_size: [H, W]",
                     "camera_matrix", "quaternion_xyzw", "OpenCV", "metres", "example:", "inside", "median |dz|"):
            assert word in out, word
    # the example file of the help is one the tool takes
    example = out.split("cat > cameras.yaml <<EOF\n")[1].split("  EOF")[0]
    frame, cams = load_calibration_file(_write_text(tmp_path / "cameras.yaml", textwrap.dedent(example)))
    assert frame == "robot_base" and sorted(cams) == ["front", "side"]
    np.testing.assert_allclose(cams["front"]["T_world_cam"][:3, 3], [0.5, 0, 1.2])
    np.testing.assert_allclose(cams["side"]["T_world_cam"][:3, 2], [0, 1, 0], atol=1e-6)  # looks along +y
    np.testing.assert_allclose(cams["side"]["K"], cams["front"]["K"])  # OpenCV centres + 0.5
    assert cams["side"]["image_size"] == (480, 640)


def _write_text(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("which", ["cam0", "cam1"])
def test_a_file_for_only_some_cameras_is_refused_naming_them(stripped, tmp_path, capsys, which):
    root, cal, _ = stripped
    f = _write(tmp_path / "one.yaml", {which: cal[which]})
    out = tmp_path / "out"
    assert main(["import", f"root={root}", f"out={out}", f"file={f}"]) == 2
    err = capsys.readouterr().err.strip()
    other = {"cam0": "cam1", "cam1": "cam0"}[which]
    assert len(err.splitlines()) == 1 and err.count("error:") == 1, err
    assert str(f) in err and f"lacks an entry for ['{other}']" in err and f"the file has ['{which}']" in err
    assert "the dataset has ['cam0', 'cam1']" in err and not out.exists()
    f = _write(tmp_path / "more.yaml", cal | {"wrist": cal["cam0"]})
    assert main(["import", f"root={root}", f"out={out}", f"file={f}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "names ['wrist'], which the dataset does not have" in err and not out.exists()


def test_a_bad_input_is_printed_once_by_the_module(tmp_path):
    """``python -m argus.calibration`` itself: one error line on stderr (no traceback, no hub download, no echo)."""
    r = subprocess.run([sys.executable, "-m", "argus.calibration", "check", f"root={tmp_path / 'none'}",
                        f"out={tmp_path / 'o'}"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.splitlines() == [
        f"error: root must be a LeRobot dataset; got '{tmp_path / 'none'}' (no meta/info.json)"], r.stderr
    assert not (tmp_path / "o").exists()


def _overhead(x: float, z: float = 1.0) -> torch.Tensor:
    """A camera at (x, 0, z) looking straight down (-z world), its x along world x."""
    T = torch.eye(4, dtype=torch.float64)
    T[:3, :3] = torch.diag(torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64))
    T[:3, 3] = torch.tensor([x, 0.0, z], dtype=torch.float64)
    return T


def test_figures_in_closed_form_two_cameras_over_a_plane():
    """Two cameras 1 m over the plane z = 0, 0.25 m apart along x, f = 32 px on 32 x 32 images: a point of one
    lands in the other 8 pixels over, so 24 of the 32 columns overlap (0.75) and depth agrees exactly; a
    calibration 1 cm too high for cam1 puts its points 10 mm in front of cam0's plane and cam0's 10 mm behind
    cam1's."""
    K = torch.tensor([[32.0, 0, 16], [0, 32.0, 16], [0, 0, 1]], dtype=torch.float64)[None]
    depth = {c: torch.ones(1, 32, 32, dtype=torch.float64) for c in ("cam0", "cam1")}
    Ks = {"cam0": K, "cam1": K}
    T = {"cam0": _overhead(0.0)[None], "cam1": _overhead(0.25)[None]}
    fig = calibration_figures(depth, Ks, T, tol_mm=5.0, center=(0.125, 0.0, 0.0))
    for p in fig["pairs"]:
        assert p["points"] == 1024 and p["inside"] == 0.75 and p["compared"] == 768
        assert abs(p["median_abs_dz_mm"]) < 1e-9 and p["within_tol"] == 1.0
    c0 = fig["cameras"]["cam0"]
    assert c0["image_size"] == [32, 32] and (c0["fx"], c0["fy"], c0["cx"], c0["cy"]) == (32.0, 32.0, 16.0, 16.0)
    assert c0["center_world_m"] == [0.0, 0.0, 1.0] and c0["distance_to_center_m"] == pytest.approx(np.hypot(0.125, 1.0))
    assert c0["axis_to_center_deg"] == pytest.approx(np.degrees(np.arctan(0.125)))
    assert c0["fov_deg"][0] == pytest.approx(2 * np.degrees(np.arctan(0.5)))
    assert all(v["ok"] is True and "tol_mm=5" in v["line"] for v in fig["verdicts"].values())

    T_wrong = {"cam0": T["cam0"], "cam1": _overhead(0.25, z=1.01)[None]}
    fig = calibration_figures(depth, Ks, T_wrong, tol_mm=5.0)
    dz = {(p["from"], p["to"]): p["median_dz_mm"] for p in fig["pairs"]}
    assert dz[("cam1", "cam0")] == pytest.approx(-10.0, abs=1e-6) and dz[("cam0", "cam1")] == pytest.approx(10.0, abs=1e-6)
    assert all(v["ok"] is False and "FAILED" in v["line"] for v in fig["verdicts"].values())
    assert calibration_figures(depth, Ks, T_wrong, tol_mm=15.0)["verdicts"]["cam0"]["ok"] is True

    # a third camera looking at another part of the plane overlaps neither: it cannot be judged
    far = {"cam0": T["cam0"], "cam1": T["cam1"], "cam2": _overhead(5.0)[None]}
    fig = calibration_figures(depth | {"cam2": depth["cam0"]}, Ks | {"cam2": K}, far, tol_mm=5.0)
    assert fig["verdicts"]["cam2"]["ok"] is None and "cannot judge" in fig["verdicts"]["cam2"]["line"]
    assert fig["verdicts"]["cam0"]["ok"] is True
    # two frames, cam1 moved on the second (as in the diverse regime): per-frame figures, and the note says so
    two = {c: torch.cat([v, v]) for c, v in depth.items()}
    fig = calibration_figures(two, {c: torch.cat([K, K]) for c in Ks}, {"cam0": torch.cat([T["cam0"]] * 2),
                              "cam1": torch.stack([_overhead(0.25), _overhead(0.5)])}, frames=[0, 9])
    assert fig["cameras"]["cam1"]["calibration_varies"] and not fig["cameras"]["cam0"]["calibration_varies"]
    assert [f["inside"] for f in fig["pairs"][0]["per_frame"]] == [0.75, 0.5] and fig["pairs"][0]["inside"] == 0.625
    assert "the calibration of ['cam1'] varies" in figures_markdown(fig)
    with pytest.raises(ValueError, match="tol_mm must be"):
        calibration_figures(depth, Ks, T, tol_mm=float("nan"))


def test_check_prints_and_writes_the_figures_and_pictures(bench_dataset_root, tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "check"
    assert main(["check", f"root={bench_dataset_root}", f"out={out}", "frames=2"]) == 0
    printed = capsys.readouterr().out
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) == 4 and Image.open(pngs[0]).size == (32 * 4, 32 * 4)
    fig = json.loads((out / "check.json").read_text())
    assert (out / "check.md").read_text() in printed and "| cam0 | cam1 |" in printed
    assert sorted(fig["cameras"]) == ["cam0", "cam1"] and len(fig["pairs"]) == 2 and len(fig["frames"]) == 2
    for p in fig["pairs"]:  # the benchmark's exact calibration and rendered depth: sub-millimetre agreement
        assert 0.5 < p["inside"] <= 1 and p["compared"] > 500 and p["median_abs_dz_mm"] < 1.0
    assert all(v["ok"] is True and f"{v['line']}" in printed for v in fig["verdicts"].values())


def test_check_fails_a_wrong_calibration(stripped, tmp_path, capsys):
    """cam1's extrinsic 5 cm off along its optical axis: its depth points land ~5 cm off cam0's surface."""
    root, cal, _ = stripped
    T = np.asarray(cal["cam1"]["T_world_cam"])
    T[:3, 3] += 0.05 * T[:3, 2]
    f = _write(tmp_path / "wrong.yaml", cal | {"cam1": cal["cam1"] | {"T_world_cam": T.tolist()}})
    assert main(["import", f"root={root}", f"out={tmp_path / 'wrong'}", f"file={f}"]) == 0
    assert main(["check", f"root={tmp_path / 'wrong'}", f"out={tmp_path / 'check'}", "frames=1"]) == 0
    fig = json.loads((tmp_path / "check" / "check.json").read_text())
    assert all(p["median_abs_dz_mm"] > 20 for p in fig["pairs"]), fig["pairs"]
    assert all(v["ok"] is False for v in fig["verdicts"].values())
    assert "cam0: FAILED" in capsys.readouterr().out
