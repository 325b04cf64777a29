"""The RGB-only backend's tables (:mod:`study.reconstruction_eval`'s JSON files, ``results/vggt_bench/``):
canonical views from a trained VGGT against sensor depth, equation 1's scale error binned by the predicted
relative rotation's error, and which file is the committed checkpoint's (by hash)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from argus_bench.tabletop.cameras import REGIONS
from study.paths import checkpoints_dir

__all__ = ["ROTATION_BINS_DEG", "across_pairs_markdown", "committed_checkpoints", "committed_sha256", "reconstruction_markdown",
           "scale_by_rotation_markdown"]

ROTATION_BINS_DEG = (0.0, 3.0, 6.0, 10.0, 20.0, 180.0)


def committed_sha256(path: str | Path | None = None) -> str | None:
    """sha256 of the committed benchmark VGGT (``<repo>/checkpoints/vggt_bench/model.safetensors`` unless
    ``path``), None when absent."""
    from argus.reconstruction.vggt import file_sha256  # the hash the reconstruction evaluation records

    p = Path(path) if path is not None else checkpoints_dir() / "vggt_bench" / "model.safetensors"
    return file_sha256(p) if p.is_file() else None


def committed_checkpoints(root: str | Path | None = None) -> dict[str, str]:
    """sha256 -> ``checkpoints/<name>`` for every committed benchmark VGGT (``vggt_bench``, ``vggt_bench_calib``,
    ...: the directories ``vggt_bench*`` under ``root``, default ``<repo>/checkpoints``)."""
    base = Path(root) if root is not None else checkpoints_dir()
    out: dict[str, str] = {}
    for d in sorted(base.glob("vggt_bench*")):
        sha = committed_sha256(d / "model.safetensors")
        if sha is not None:
            out[sha] = f"checkpoints/{d.name}"
    return out


def reconstruction_markdown(path: str | Path, committed: Mapping[str, str] | None = None) -> str:
    """The RGB-only backend against sensor depth (:mod:`study.reconstruction_eval`'s JSON) as markdown;
    ``committed``: sha256 -> name of the committed checkpoints (:func:`committed_checkpoints`): the file whose
    model one of them is says so."""
    d = json.loads(Path(path).read_text())
    t = d.get("targets", {})
    model = d.get("model", {})
    named = committed or {}
    mark = f" **This is the committed `{named[d['sha256']]}`.**" if d.get("sha256") in named else ""
    data = model.get("data")
    lines = [f"### `{Path(path).as_posix()}`", "",
             f"`{d['weights']}` ({model.get('steps', '?')} steps, {float(model.get('train_seconds', 0)) / 60:.0f} min of training"
             + (f" from `{model['init']}`" if model.get("init") else "")
             + (f" on {', '.join(f'`{x}`' for x in data)}" if data else "") + "), "
             f"tasks {', '.join(d['tasks'])}, {d['layouts']} evaluation layouts per region, expert frames {d['frames']} "
             f"; model sha256 {str(d.get('sha256', '?'))[:12]}. Canonical views from RGB alone vs from sensor depth, same observations; "
             f"targets: depth AbsRel <= {t.get('canonical_depth_abs_rel')}, PSNR >= {t.get('canonical_psnr_db')} dB, "
             f"coverage >= {100 * float(t.get('coverage_ratio', 0)):.0f}%.{mark}", "",
             "| alignment | canonical depth AbsRel | PSNR (dB) | coverage | worst region | per-view depth AbsRel "
             "| at each view's best scale | scale error | rotation error (deg) | translation direction (deg) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    results = {a: r for a, r in d["results"].items() if a != "across_pairs"}
    for a, r in results.items():
        best = r.get("view_depth_abs_rel_median_scaled")
        lines.append(f"| {a} | {r['canonical_depth_abs_rel']:.3f} | {r['canonical_psnr_db']:.1f} | {100 * r['coverage_ratio']:.0f}% "
                     f"| {100 * r['coverage_ratio_min_region']:.0f}% | {r['view_depth_abs_rel_median']:.3f} "
                     f"| {'–' if best is None else f'{best:.3f}'} "
                     f"| {r['view_scale_error_median']:.3f} | {r['rotation_error_deg_median']:.1f} "
                     f"| {r['translation_dir_error_deg_median']:.1f} |")
    # equation 1: its scale is only as good as the predicted relative pose (a calibration-conditioned model is given it)
    if "pair" in results and not model.get("calibration_conditioned"):
        lines += ["", "Equation 1's scale error by the predicted relative rotation's error (pair alignment; per bin the "
                  "median over samples of the mean scale error of a sample's views, and the number of samples):", "",
                  scale_by_rotation_markdown(results["pair"])]
    if "across_pairs" in d["results"]:
        lines += ["", across_pairs_markdown(d["results"]["across_pairs"])]
    first = next(iter(results))
    lines += ["", f"Per task and region ({first}): canonical depth AbsRel / PSNR dB / coverage.", "",
              "| task | " + " | ".join(f"({r})" for r in REGIONS) + " |", "|---|" + "---:|" * len(REGIONS)]
    for task, regs in results[first]["per_task_region"].items():
        lines.append(f"| {task} | " + " | ".join(
            f"{regs[r]['depth_abs_rel']:.3f} / {regs[r]['psnr_db']:.1f} / {100 * regs[r]['coverage_ratio']:.0f}%" for r in REGIONS) + " |")
    return "\n".join(lines) + "\n"


def across_pairs_markdown(across: Mapping[str, Any]) -> str:
    """How much each backend's canonical view moves when the same state is seen from a region's camera pair instead
    of the reference (training) pair: depth AbsRel / PSNR dB between the two canonical views, pooled over the tasks
    per region (:func:`study.reconstruction_eval.pool_canonical`) and over everything."""
    from study.reconstruction_eval import pool_canonical

    rows = {"sensor": "sensor depth", "rgb": f"RGB only ({across.get('align', '?')})",
            "rgb_reference_vs_sensor_reference": f"RGB vs sensor depth, both from the {across['reference']} pair"}
    per = across["per_task_region"]
    lines = [f"Canonical view from each region's camera pair against the same state's view from the `{across['reference']}` "
             "pair (what a head trained on that pair meets), per backend: depth AbsRel / PSNR (dB) between the two "
             "views, pooled over the tasks.", "",
             "| backend | all | " + " | ".join(f"({r})" for r in REGIONS) + " |", "|---|---:|" + "---:|" * len(REGIONS)]
    for k, label in rows.items():
        if k not in across:
            continue
        cells = []
        for r in REGIONS:
            p = pool_canonical([per[t][r][k] for t in per if r in per[t]])
            cells.append(f"{p['canonical_depth_abs_rel']:.3f} / {p['canonical_psnr_db']:.1f}")
        a = across[k]
        lines.append(f"| {label} | {a['canonical_depth_abs_rel']:.3f} / {a['canonical_psnr_db']:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def scale_by_rotation_markdown(result: Mapping[str, Any], bins: Sequence[float] = ROTATION_BINS_DEG) -> str:
    """A one-row table: per bin of the relative rotation error (deg), the median over its samples of
    each sample's mean view scale error, and how many samples, from one alignment's ``per_task_region``."""
    rot, err = [], []
    for regs in result["per_task_region"].values():
        for cell in regs.values():
            v = cell["views"]
            n = len(v["rotation_deg"])
            rot += list(v["rotation_deg"])
            err += list(np.asarray(v["scale_error"], float).reshape(n, -1).mean(1))
    rot_a, err_a = np.asarray(rot, float), np.asarray(err, float)
    heads, cells = [], []
    for lo, hi in zip(bins[:-1], bins[1:]):
        m = (rot_a >= lo) & (rot_a < hi)
        heads.append(f"{lo:g}-{hi:g} deg")
        cells.append(f"{np.median(err_a[m]):.2f} (n={int(m.sum())})" if m.any() else "–")
    return "| rotation error | " + " | ".join(heads) + " |\n|---|" + "---:|" * len(heads) + "\n| scale error | " + " | ".join(cells) + " |"
