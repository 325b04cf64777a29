"""How well an RGB-only backend (a trained VGGT) stands in for sensor depth, measured where ARGUS uses it.

    python -m study reconstruction weights=checkpoints/vggt_bench [tasks=pick_place,stack]
        [layouts=10] [frames=0,25,50] [seed=0] [align=known_poses,pair,depth_consistency] [image_size=64]
        [out=results/vggt_bench/canonical_repose.json] [figure=docs/vggt_bench_repose.png]   (figure= to skip it)
        [reference=fixed]   (also compare each region's canonical view with the fixed pair's, per backend)

For every region (a)-(e) and task, ``layouts`` evaluation episodes (the study's seeds,
:func:`argus_bench.evaluate.eval_seeds`: layouts and camera pairs no demonstration used) are played by
the scripted expert and observed at the steps in ``frames`` (the arm away, reaching, carrying). Each
observation goes through the ARGUS layer twice, with the sensor-depth backend and with the RGB-only one,
and the two canonical views are compared:

- ``canonical_depth_abs_rel``: mean |d_rgb - d_sensor| / d_sensor over pixels both cover (alpha > 0.5);
- ``canonical_psnr_db``: RGB PSNR over the same pixels (pooled squared error);
- ``coverage_ratio``: pixels the RGB-only view covers / pixels the sensor view covers.

Per input view (the reason behind those): depth AbsRel after equation 1's scale against the sensor depth
at the same pixels, the scale error ``|median(d_sensor / d_rgb) - 1|``, the AbsRel left at each view's best
(median) scale (the depth map's shape error alone), and the relative pose error
between the two cameras (rotation, and translation direction) of the predicted cameras.

Across camera pairs (``reference=fixed``): each state is observed once more from the fixed regime's training pair,
and each backend's canonical view from the region's pair is compared with its own view from the training pair
(``across_pairs``). This is what a policy trained on the fixed pair meets in a region: sensor depth draws about the
same canonical view from any pair; an RGB-only backend whose error changes with the pair draws another one.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, get_args

import numpy as np
import torch
from torch import Tensor

from argus.align import AlignMode
from argus.cli import parse_kv, run_tool, to_int, to_list
from argus.geometry import rotation_angle_deg
from study.paths import config_dir

__all__ = ["canonical_metrics", "collect_observation_pairs", "collect_observations", "evaluate_backend", "pool_canonical", "view_metrics"]

DEFAULTS: dict[str, str] = {"weights": "checkpoints/vggt_bench", "tasks": "pick_place,stack", "layouts": "10",
                            "frames": "0,25,50", "seed": "0", "align": "known_poses,pair,depth_consistency", "image_size": "64",
                            "out": "results/vggt_bench/canonical_repose.json", "figure": "docs/vggt_bench_repose.png",
                            "reference": ""}


def canonical_metrics(ref_image: Tensor, ref_depth: Tensor, ref_alpha: Tensor, image: Tensor, depth: Tensor,
                      alpha: Tensor, threshold: float = 0.5) -> dict[str, float]:
    """Compare a canonical render with the reference (sensor-depth) one.

    Args: ``*_image [B, 3, h, w]``, ``*_depth [B, 1, h, w]``, ``*_alpha [B, 1, h, w]``.
    Returns pooled ``depth_abs_rel``, ``psnr_db`` (co-covered pixels), ``coverage_ratio`` and the pixel counts.
    """
    ref_cov, cov = ref_alpha > threshold, alpha > threshold
    both = (ref_cov & cov & (ref_depth > 0))[:, 0]  # [B, h, w]
    n = int(both.sum())
    if n == 0:
        return {"depth_abs_rel": math.nan, "psnr_db": math.nan, "coverage_ratio": float(cov.sum()) / max(float(ref_cov.sum()), 1.0),
                "co_covered_pixels": 0, "reference_pixels": int(ref_cov.sum())}
    d_ref, d = ref_depth[:, 0][both], depth[:, 0][both]
    mse = float(((image - ref_image).permute(0, 2, 3, 1)[both] ** 2).mean())
    return {"depth_abs_rel": float(((d - d_ref).abs() / d_ref).mean()),
            "psnr_db": float(10 * math.log10(1.0 / max(mse, 1e-12))),
            "coverage_ratio": float(cov.sum()) / max(float(ref_cov.sum()), 1.0),
            "co_covered_pixels": n, "reference_pixels": int(ref_cov.sum())}


def pool_canonical(cells: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Pool :func:`canonical_metrics` over cells (task x region): depth AbsRel and PSNR (through the mean squared
    error) weighted by co-covered pixels, coverage by reference pixels, and the worst cell's coverage. A cell that
    the render does not cover at all counts in the coverage and has no weight in the rest; none covered: NaN."""
    w = np.array([c["co_covered_pixels"] for c in cells], float)
    hit = [c for c, wi in zip(cells, w) if wi > 0]
    if hit:
        wh = w[w > 0]
        absrel = float(np.average([c["depth_abs_rel"] for c in hit], weights=wh))
        psnr = float(-10 * np.log10(np.average([10 ** (-c["psnr_db"] / 10) for c in hit], weights=wh)))
    else:
        absrel = psnr = math.nan
    ref = sum(c["reference_pixels"] for c in cells)
    return {"canonical_depth_abs_rel": absrel, "canonical_psnr_db": psnr,
            "coverage_ratio": float(sum(c["coverage_ratio"] * c["reference_pixels"] for c in cells) / max(ref, 1)),
            "coverage_ratio_min_region": float(min(c["coverage_ratio"] for c in cells))}


def view_metrics(rec, scale: Tensor, sensor_depth: Tensor, K_in: Tensor, T_world_cam: Tensor) -> dict[str, list[float]]:
    """Per-view errors of a model-frame reconstruction (``rec``: :class:`~argus.reconstruction.ReconstructionOutput`).

    Args:
        scale: ``[B]`` the alignment's scale, or ``[B, V]`` one per view (``AlignedCloud.view_scale``);
            ``sensor_depth [B, V, H, W]`` metres; ``K_in [B, V, 3, 3]`` of the
            H x W input; ``T_world_cam [B, V, 4, 4]`` the true poses.
    Returns lists: ``depth_abs_rel`` and ``scale_error`` per view, ``rotation_deg`` / ``translation_dir_deg`` per
    sample (camera 1 relative to camera 0).
    """
    B, V, h, w = rec.depth.shape
    H, W = sensor_depth.shape[-2:]
    # the output grid's pixel centres in the input image: same ray through K_out and K_in
    u = torch.arange(w, dtype=torch.float64) + 0.5
    v = torch.arange(h, dtype=torch.float64) + 0.5
    Ko, Ki = rec.intrinsics.double(), K_in.double()
    x = (u[None, None, None, :] - Ko[..., 0, 2, None, None]) / Ko[..., 0, 0, None, None] * Ki[..., 0, 0, None, None] + Ki[..., 0, 2, None, None]
    y = (v[None, None, :, None] - Ko[..., 1, 2, None, None]) / Ko[..., 1, 1, None, None] * Ki[..., 1, 1, None, None] + Ki[..., 1, 2, None, None]
    xi = x.floor().long().clamp(0, W - 1).expand(B, V, h, w)
    yi = y.floor().long().clamp(0, H - 1).expand(B, V, h, w)
    ref = sensor_depth.flatten(-2).gather(-1, (yi * W + xi).flatten(-2)).reshape(B, V, h, w)
    pred = rec.depth * (scale[:, :, None, None] if scale.ndim == 2 else scale[:, None, None, None])
    ok = (ref > 0) & torch.isfinite(ref) & rec.valid
    absrel, scale_err, oracle = [], [], []
    for b in range(B):  # per-view summaries (a few dozen views: not a hot path)
        for i in range(V):
            m = ok[b, i]
            r, p = ref[b, i][m], pred[b, i][m]
            k = float((r / p.clamp(min=1e-9)).median())
            absrel.append(float(((p - r).abs() / r).mean()))
            scale_err.append(abs(k - 1))
            oracle.append(float(((p * k - r).abs() / r).mean()))  # the depth map's shape error alone
    Tp = rec.T_model_cam
    R_rel_pred = Tp[:, 0, :3, :3].transpose(-1, -2) @ Tp[:, 1, :3, :3]
    R_rel_gt = T_world_cam[:, 0, :3, :3].transpose(-1, -2) @ T_world_cam[:, 1, :3, :3]
    t_pred = (Tp[:, 0, :3, :3].transpose(-1, -2) @ (Tp[:, 1, :3, 3] - Tp[:, 0, :3, 3])[..., None])[..., 0]
    t_gt = (T_world_cam[:, 0, :3, :3].transpose(-1, -2) @ (T_world_cam[:, 1, :3, 3] - T_world_cam[:, 0, :3, 3])[..., None])[..., 0]
    cos = (t_pred * t_gt).sum(-1) / (t_pred.norm(dim=-1) * t_gt.norm(dim=-1)).clamp(min=1e-12)
    return {"depth_abs_rel": absrel, "scale_error": scale_err, "depth_abs_rel_median_scaled": oracle,
            "rotation_deg": rotation_angle_deg(R_rel_pred.transpose(-1, -2) @ R_rel_gt).tolist(),
            "translation_dir_deg": torch.rad2deg(torch.arccos(cos.clamp(-1, 1))).tolist()}


def collect_observations(task: str, region: str, layouts: int, frames: Sequence[int], seed: int = 0,
                         image_size: int = 64) -> list[dict[str, Any]]:
    """The expert's evaluation episodes in ``region`` observed at the steps ``frames`` (policy-batch format)."""
    return _observe(task, region, layouts, frames, seed, image_size, None)[0]


def collect_observation_pairs(task: str, region: str, layouts: int, frames: Sequence[int], seed: int = 0,
                              image_size: int = 64, reference: str = "fixed") -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """As :func:`collect_observations`, and each observed state once more from the ``reference`` regime's cameras
    (``fixed``: the pair the fixed regime trains on): the same scene, two camera pairs."""
    return _observe(task, region, layouts, frames, seed, image_size, reference)


def _observe(task: str, region: str, layouts: int, frames: Sequence[int], seed: int, image_size: int,
             reference: str | None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    from argus_bench.evaluate import eval_seeds
    from argus_bench.tabletop.cameras import resolve_cameras
    from argus_bench.tabletop.env import TabletopEnv

    env = TabletopEnv(task, image_size=image_size)
    ref_poses = None if reference is None else resolve_cameras(reference, np.random.default_rng(0), env.fovy)
    out: list[dict[str, Any]] = []
    out_ref: list[dict[str, Any]] = []
    try:
        for k in range(int(layouts)):
            so, sc = eval_seeds(int(seed), region, k)
            obs, _ = env.reset(options={"cameras": region, "object_seed": so, "camera_seed": sc})
            expert = env.expert()
            for t in range(max(frames) + 1):
                if t in frames:
                    out.append(obs)
                    if ref_poses is not None:  # same state from the reference pair, then the episode's cameras back
                        own = list(env.camera_poses)
                        env.set_cameras(ref_poses)
                        out_ref.append(env.observe())
                        env.set_cameras(own)
                obs, *_ = env.step(expert.act())
    finally:
        env.close()
    return out, out_ref


def _layer(overrides: list[str]):
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["dataset=tabletop", "preprocess=argus", "output_dir=/tmp", *overrides])
    return instantiate(cfg.preprocess)


def _canonical_views(obs: list[dict[str, Any]], task: str, ref, L, aligns: Sequence[str]):
    """One batch of observations through the sensor-depth layer ``ref`` and the RGB-only layer ``L`` (one
    reconstruction, rendered per alignment mode). Returns (sensor render, reconstruction, {align: render},
    (sensor depth, K, T_world_cam) of the views)."""
    from argus_bench.evaluate import to_policy_observation
    from argus.align import align_to_world
    from argus.layer import validate_views
    from policies.common import gather_views, obs_to_batch

    flat = obs_to_batch(to_policy_observation(obs, task), torch.device("cpu"))
    batch = {k: v[:, None] for k, v in flat.items()}
    out_ref, _, _ = ref.run_layer(batch)
    views = gather_views(batch, ref.cameras, calibration=True, depth=True, where="reconstruction_eval")
    img, K, T, dep = (x.flatten(0, 1) for x in (views["images"], views["K"], views["T_world_cam"], views["depth"]))
    if dep.ndim == 5:
        dep = dep[:, :, 0]
    im, Kv, Tv, _ = validate_views(img, K, T, None)
    rec = L.reconstruction(im, Kv, Tv, None)  # once: the alignment modes share it
    outs = {a: L.render(align_to_world(rec, Tv, a, L.conf_percentile, L.conf_threshold, L.workspace)) for a in aligns}
    return out_ref, rec, outs, (dep, K, T)


def _cross(ref_out, out) -> dict[str, float]:
    return canonical_metrics(ref_out.image, ref_out.depth, ref_out.mask, out.image, out.depth, out.mask)


@torch.no_grad()
def evaluate_backend(weights: str, tasks: Sequence[str], layouts: int, frames: Sequence[int], seed: int,
                     aligns: Sequence[str], image_size: int = 64,
                     reference: str | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Metrics per (align mode, task, region) and pooled per align mode; also the first layout's views (figure).

    ``reference`` (e.g. ``fixed``): each state is also observed from that regime's camera pair, and the canonical
    view from the region's pair is compared with the one from the reference pair, per backend
    (``across_pairs``: ``sensor`` and ``rgb``, the RGB one for the first align mode). Sensor depth draws nearly the
    same canonical view from any pair; where the RGB one moves more, a policy trained on the reference pair's
    views meets views it has not seen.
    """
    from argus_bench.tabletop.cameras import REGIONS

    ref = _layer(["reconstruction=depth"])
    L = _layer(["reconstruction=vggt", f"reconstruction.weights={weights}", "reconstruction.image_width=null"]).layer
    res: dict[str, Any] = {a: {} for a in aligns}
    across: dict[str, Any] = {}
    pictures: dict[str, Any] = {}
    for task in tasks:
        for region in REGIONS:
            if reference is None:
                obs, obs_ref = collect_observations(task, region, layouts, frames, seed, image_size), None
            else:
                obs, obs_ref = collect_observation_pairs(task, region, layouts, frames, seed, image_size, reference)
            out_ref, rec, outs, (dep, K, T) = _canonical_views(obs, task, ref, L, aligns)
            for a in aligns:
                vm = view_metrics(rec, outs[a].cloud.view_scale, dep, K, T)
                res[a].setdefault(task, {})[region] = {**_cross(out_ref, outs[a]), "views": vm}
            pictures[f"{task}/{region}"] = (out_ref.image[0], outs[aligns[0]].image[0])
            if obs_ref is not None:
                ref_sensor, _, ref_rgb, _ = _canonical_views(obs_ref, task, ref, L, aligns[:1])
                across.setdefault(task, {})[region] = {
                    "sensor": _cross(ref_sensor, out_ref), "rgb": _cross(ref_rgb[aligns[0]], outs[aligns[0]]),
                    "rgb_reference_vs_sensor_reference": _cross(ref_sensor, ref_rgb[aligns[0]])}
    summary: dict[str, Any] = {}
    for a in aligns:
        cells = [c for t in res[a].values() for c in t.values()]
        views = {k: [x for c in cells for x in c["views"][k]] for k in cells[0]["views"]}
        summary[a] = {**pool_canonical(cells),
                      "view_depth_abs_rel_median": float(np.median(views["depth_abs_rel"])),
                      "view_scale_error_median": float(np.median(views["scale_error"])),
                      "view_depth_abs_rel_median_scaled": float(np.median(views["depth_abs_rel_median_scaled"])),
                      "rotation_error_deg_median": float(np.median(views["rotation_deg"])),
                      "translation_dir_error_deg_median": float(np.median(views["translation_dir_deg"])),
                      "per_task_region": res[a]}
    if across:
        cells = [c for t in across.values() for c in t.values()]
        summary["across_pairs"] = {"reference": reference, "align": aligns[0],
                                   **{k: pool_canonical([c[k] for c in cells]) for k in cells[0]},
                                   "per_task_region": across}
    return summary, pictures


def _figure(pictures: dict[str, Any], path: Path) -> None:
    """One row per task, one column pair per region: (sensor depth | RGB only) canonical views."""
    from PIL import Image

    tasks = sorted({k.split("/")[0] for k in pictures})
    regions = sorted({k.split("/")[1] for k in pictures})
    pix = lambda t: t.permute(1, 2, 0).clamp(0, 1).numpy()  # noqa: E731
    gap = lambda a: np.ones((a.shape[0], 4, 3))  # noqa: E731
    rows = []
    for t in tasks:
        cells = []
        for r in regions:
            a, b = pictures[f"{t}/{r}"]
            cells += [pix(a), pix(b), gap(pix(a))]
        rows.append(np.concatenate(cells[:-1], 1))
    img = (np.concatenate(rows, 0) * 255).astype(np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).resize((img.shape[1] * 2, img.shape[0] * 2), Image.NEAREST).save(path)


def parse_args(argv: Sequence[str]) -> dict[str, Any]:
    """The typed arguments (ValueError naming a bad one); nothing is loaded."""
    a = parse_kv(argv, DEFAULTS)
    out = {"weights": a["weights"], "tasks": to_list("tasks", a["tasks"]), "layouts": to_int("layouts", a["layouts"], 1),
           "frames": sorted(set(to_list("frames", a["frames"], int))), "seed": to_int("seed", a["seed"], 0),
           "align": to_list("align", a["align"]), "image_size": to_int("image_size", a["image_size"], 1),
           "out": a["out"], "figure": a["figure"], "reference": a["reference"] or None}
    for k in ("tasks", "frames", "align"):
        if not out[k]:
            raise ValueError(f"{k} must name at least one; got {a[k]!r}")
    if min(out["frames"]) < 0:
        raise ValueError(f"frames must be steps >= 0; got {a['frames']!r}")
    if out["reference"] not in (None, "fixed"):
        raise ValueError(f"reference must be fixed (the fixed regime's camera pair) or empty; got {a['reference']!r}")
    modes = get_args(AlignMode)
    if any(m not in modes for m in out["align"]):
        raise ValueError(f"align must be a comma-separated list of {', '.join(modes)}; got {a['align']!r}")
    if not (Path(a["weights"]) / "model.safetensors").is_file():
        raise ValueError(f"weights must be a directory written by python -m training.vggt.train "
                         f"(config.json + model.safetensors); got {a['weights']!r} (make vggt-tabletop trains one)")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    def body(args: dict[str, Any]) -> None:
        weights, tasks, layouts, frames, seed = args["weights"], args["tasks"], args["layouts"], args["frames"], args["seed"]
        summary, pictures = evaluate_backend(weights, tasks, layouts, frames, seed, args["align"], args["image_size"],
                                             args["reference"])
        meta = {"weights": weights, "tasks": tasks, "layouts": layouts, "frames": frames, "seed": seed,
                "targets": {"canonical_depth_abs_rel": 0.05, "canonical_psnr_db": 20.0, "coverage_ratio": 0.8}}
        from argus.reconstruction.vggt import file_sha256

        meta["sha256"] = file_sha256(Path(weights) / "model.safetensors")  # which model, whatever the directory holds later
        export_meta = Path(weights) / "argus_vggt.json"
        if export_meta.is_file():
            meta["model"] = json.loads(export_meta.read_text())
        from argus.io import atomic_write_text

        out = Path(str(args["out"]))
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(json.dumps({**meta, "results": summary}, indent=1), out)
        if args["figure"]:
            _figure(pictures, Path(str(args["figure"])))
        for a, s in summary.items():
            if a == "across_pairs":
                for k in ("sensor", "rgb"):
                    print(f"across pairs ({k}): region pair vs {s['reference']} pair, canonical depth AbsRel "
                          f"{s[k]['canonical_depth_abs_rel']:.4f}, PSNR {s[k]['canonical_psnr_db']:.2f} dB, "
                          f"coverage {s[k]['coverage_ratio']:.1%}")
                continue
            print(f"align={a}: canonical depth AbsRel {s['canonical_depth_abs_rel']:.4f}, PSNR {s['canonical_psnr_db']:.2f} dB, "
                  f"coverage {s['coverage_ratio']:.1%} (worst region {s['coverage_ratio_min_region']:.1%}); per view: depth "
                  f"AbsRel {s['view_depth_abs_rel_median']:.4f} ({s['view_depth_abs_rel_median_scaled']:.4f} at each view's best scale), scale error {s['view_scale_error_median']:.4f}, rotation "
                  f"{s['rotation_error_deg_median']:.2f} deg, translation direction {s['translation_dir_error_deg_median']:.2f} deg")
        print(f"wrote {out}")

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
