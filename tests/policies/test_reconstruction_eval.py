"""The RGB-only backend evaluation (study.reconstruction_eval) against cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from study.reconstruction_eval import canonical_metrics, collect_observations, main, view_metrics
from argus.reconstruction import DepthReconstruction


def _views(B: int = 2, H: int = 8, W: int = 10):
    """Two cameras 0.3 m apart looking down +z of the world at a plane 1.2-1.5 m away."""
    K = torch.tensor([[8.0, 0, W / 2], [0, 8.0, H / 2], [0, 0, 1]]).expand(B, 2, 3, 3).clone()
    T = torch.eye(4).expand(B, 2, 4, 4).clone()
    T[:, 1, 0, 3] = 0.3
    depth = torch.linspace(1.2, 1.5, H * W).reshape(H, W).expand(B, 2, H, W).clone()
    images = torch.rand(B, 2, 3, H, W, generator=torch.Generator().manual_seed(0))
    return images, K, T, depth


def test_canonical_metrics_identical_and_known_error():
    img = torch.rand(2, 3, 6, 6)
    depth = torch.full((2, 1, 6, 6), 2.0)
    alpha = torch.ones(2, 1, 6, 6)
    same = canonical_metrics(img, depth, alpha, img, depth, alpha)
    assert same["depth_abs_rel"] == 0 and same["coverage_ratio"] == 1 and same["psnr_db"] > 100
    # 10% deeper everywhere, RGB off by 0.1 everywhere (PSNR 20 dB), and half the pixels uncovered
    alpha2 = alpha.clone()
    alpha2[..., :3, :] = 0
    m = canonical_metrics(img, depth, alpha, (img + 0.1), depth * 1.1, alpha2)
    assert m["depth_abs_rel"] == pytest.approx(0.1, rel=1e-5)
    assert m["psnr_db"] == pytest.approx(20.0, abs=1e-3)
    assert m["coverage_ratio"] == pytest.approx(0.5) and m["co_covered_pixels"] == 2 * 3 * 6
    none = canonical_metrics(img, depth, alpha, img, depth, torch.zeros_like(alpha))
    assert math.isnan(none["depth_abs_rel"]) and none["coverage_ratio"] == 0


def test_view_metrics_recover_an_exact_emulated_model():
    """Sensor depth expressed in an emulated model frame at scale 0.37: equation 1 undoes the scale, so every
    per-view error is zero."""
    images, K, T, depth = _views()
    rec = DepthReconstruction(emulate_model_frame=True, scale=0.37)(images, K, T, depth)
    scale = torch.full((2,), 1 / 0.37)
    vm = view_metrics(rec, scale, depth, K, T)
    assert max(vm["depth_abs_rel"]) < 1e-5 and max(vm["scale_error"]) < 1e-5
    assert max(vm["rotation_deg"]) < 1e-2 and max(vm["translation_dir_deg"]) < 1e-2
    off = view_metrics(rec, scale * 1.05, depth, K, T)  # a 5% scale error shows as AbsRel 0.05
    assert off["depth_abs_rel"][0] == pytest.approx(0.05, rel=1e-4)
    assert off["scale_error"][0] == pytest.approx(1 - 1 / 1.05, abs=1e-4)


def test_collect_observations_uses_the_expert_and_eval_seeds():
    obs = collect_observations("pick_place", "c", layouts=1, frames=[0, 3], image_size=32)
    assert len(obs) == 2
    assert obs[0]["observation.images.cam0"].shape == (32, 32, 3)
    assert not (obs[0]["observation.state"] == obs[1]["observation.state"]).all()  # the expert moved the arm


def test_cli_refuses_a_missing_model(tmp_path, capsys):
    assert main([f"weights={tmp_path}"]) == 2
    assert "model.safetensors" in capsys.readouterr().err


def test_scale_error_by_rotation_bins_a_hand_made_result():
    from study.report.reconstruction import scale_by_rotation_markdown

    # two cells, three samples of two views each: rotation errors 1, 4 and 30 degrees
    result = {"per_task_region": {
        "pick_place": {"a": {"views": {"rotation_deg": [1.0, 30.0], "scale_error": [0.1, 0.3, 0.9, 1.1]}}},
        "stack": {"a": {"views": {"rotation_deg": [4.0], "scale_error": [0.2, 0.4]}}},
    }}
    md = scale_by_rotation_markdown(result, bins=(0.0, 3.0, 6.0, 180.0))
    assert md.splitlines()[0] == "| rotation error | 0-3 deg | 3-6 deg | 6-180 deg |"
    assert md.splitlines()[2] == "| scale error | 0.20 (n=1) | 0.30 (n=1) | 1.00 (n=1) |"


def test_report_names_whichever_committed_checkpoint_a_file_measured(tmp_path):
    """Each committed benchmark VGGT (checkpoints/vggt_bench*, by hash) marks the results file of its own model."""
    import json

    from argus.reconstruction.vggt import file_sha256
    from study.report.reconstruction import committed_checkpoints, reconstruction_markdown

    for name, payload in (("vggt_bench", b"eq1"), ("vggt_bench_calib", b"calib"), ("other", b"x")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "model.safetensors").write_bytes(payload)
    committed = committed_checkpoints(tmp_path)
    assert sorted(committed.values()) == ["checkpoints/vggt_bench", "checkpoints/vggt_bench_calib"]
    cell = {"depth_abs_rel": 0.1, "psnr_db": 20.0, "coverage_ratio": 0.9,
            "views": {"rotation_deg": [0.0], "scale_error": [0.0, 0.0]}}
    summary = {"canonical_depth_abs_rel": 0.1, "canonical_psnr_db": 20.0, "coverage_ratio": 0.9,
               "coverage_ratio_min_region": 0.8, "view_depth_abs_rel_median": 0.1, "view_scale_error_median": 0.0,
               "view_depth_abs_rel_median_scaled": 0.1, "rotation_error_deg_median": 0.0,
               "translation_dir_error_deg_median": 0.0,
               "per_task_region": {"pick_place": {r: cell for r in "abcde"}}}
    result = tmp_path / "r.json"
    for folder, name in (("vggt_bench_calib", "checkpoints/vggt_bench_calib"), ("vggt_bench", "checkpoints/vggt_bench"),
                         ("other", None)):
        sha = file_sha256(tmp_path / folder / "model.safetensors")
        result.write_text(json.dumps({"weights": "w", "tasks": ["pick_place"], "layouts": 1, "frames": [0], "sha256": sha,
                                      "results": {"known_poses": summary}}))
        md = reconstruction_markdown(result, committed)
        assert (f"This is the committed `{name}`" in md) if name else "This is the committed" not in md


def test_pooling_gives_an_uncovered_region_no_weight_but_counts_its_coverage():
    from study.reconstruction_eval import pool_canonical

    a = {"depth_abs_rel": 0.1, "psnr_db": 20.0, "coverage_ratio": 1.0, "co_covered_pixels": 300, "reference_pixels": 300}
    b = {"depth_abs_rel": 0.3, "psnr_db": 10.0, "coverage_ratio": 0.5, "co_covered_pixels": 100, "reference_pixels": 200}
    empty = {"depth_abs_rel": float("nan"), "psnr_db": float("nan"), "coverage_ratio": 0.0, "co_covered_pixels": 0,
             "reference_pixels": 500}
    p = pool_canonical([a, b, empty])
    assert p["canonical_depth_abs_rel"] == pytest.approx((0.1 * 300 + 0.3 * 100) / 400)
    assert p["canonical_psnr_db"] == pytest.approx(-10 * np.log10((300 * 0.01 + 100 * 0.1) / 400))
    assert p["coverage_ratio"] == pytest.approx((300 + 100) / 1000) and p["coverage_ratio_min_region"] == 0.0
    assert np.isnan(pool_canonical([empty])["canonical_depth_abs_rel"])


def test_observation_pairs_show_one_state_from_the_region_and_from_the_fixed_pair():
    from argus.schema import T_key
    from argus_bench.tabletop.cameras import FIXED_POSES
    from study.reconstruction_eval import collect_observation_pairs

    obs, ref = collect_observation_pairs("pick_place", "d", layouts=1, frames=[0, 3], image_size=32)
    assert len(obs) == len(ref) == 2
    alone = collect_observations("pick_place", "d", layouts=1, frames=[0, 3], image_size=32)
    for o, r, a in zip(obs, ref, alone):
        # the same scene (the re-pose refreshes the kinematics the step's observation read one substep earlier)
        assert np.allclose(o["observation.state"], r["observation.state"], atol=5e-3)
        assert (o["observation.images.cam0"] == a["observation.images.cam0"]).all()  # the region's views untouched
        T = r[T_key("cam0")].reshape(4, 4)
        assert np.allclose(T, FIXED_POSES[0].T_world_cam(), atol=1e-5)
        assert not np.allclose(o[T_key("cam0")].reshape(4, 4), T, atol=1e-3)


def test_across_pairs_table_pools_tasks_per_region_from_a_hand_made_result():
    from study.report.reconstruction import across_pairs_markdown

    def cell(absrel, psnr, n):
        return {"depth_abs_rel": absrel, "psnr_db": psnr, "coverage_ratio": 1.0, "co_covered_pixels": n,
                "reference_pixels": n}

    per = {t: {r: {"sensor": cell(0.01, 30.0, 100), "rgb": cell(0.1 if t == "a" else 0.3, 20.0, 100)} for r in "abcde"}
           for t in ("a", "b")}
    across = {"reference": "fixed", "align": "known_poses", "sensor": {"canonical_depth_abs_rel": 0.01, "canonical_psnr_db": 30.0},
              "rgb": {"canonical_depth_abs_rel": 0.2, "canonical_psnr_db": 20.0}, "per_task_region": per}
    rows = across_pairs_markdown(across).splitlines()
    assert rows[-2].startswith("| sensor depth | 0.010 / 30.0 | 0.010 / 30.0 |")
    assert rows[-1].startswith("| RGB only (known_poses) | 0.200 / 20.0 | 0.200 / 20.0 |")  # (0.1 + 0.3) / 2 per region
