"""Tables and figures from committed evaluation results, never typed by hand.

``python -m study.report results/<dir>/*.json``
    one row per file (a ``results.json`` written by :func:`argus_bench.evaluate.evaluate_policy`,
    e.g. by ``eval.py results_file=...``), the paper's layout (successes out of K per region,
    mean +- s.e.), with the training wall time and step when the file records them.

``python -m study.report offsets results/...json``
    success vs how far the episode's cameras are from the ``fixed`` regime's pair (degrees).

``python -m study.report study [results_dir=results] [out=docs/results.md] [readme=README.md]``
    the viewpoint study: every cell file ``<results_dir>/<task>/<regime>/<method>/seed<S>.json``
    (:func:`cell_path`, written by ``train.py final_eval.publish=true`` or ``python -m study.grid``)
    -> ``docs/results.md`` (per task and regime: methods x regions, successes averaged over seeds,
    mean +- s.e. over the five regions, the seeds and training time behind each row) and a bar chart
    PNG beside it (regions x methods, error bars); the README's headline table between its
    ``study`` markers is rewritten too (``readme=`` to skip).
"""

from __future__ import annotations

import functools
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from argus_bench.tabletop.cameras import REGIONS
from argus_bench.evaluate import EvalResult, markdown_table
from argus.cli import parse_kv, run
from argus.io import atomic_write_text
from policies.evaluation import cell_path

__all__ = ["Cell", "cell_path", "curves_figure", "demos_figure", "demos_points", "headline_markdown", "load_cells", "load_curves", "passes_to", "report", "speedup", "study_figure", "study_markdown", "study_report"]

_SEED_FILE = re.compile(r"^seed(\d+)\.json$")

METHOD_ORDER = ("dp_argus", "dp_argus_vggt", "dp_argus_features", "dp_argus_learned_camera", "dp_none", "dp_kyc",
                "dp_kyc_absolute", "dp_vista_depth", "dda_argus", "dda_none")
"""Row order of the study's tables (others follow, sorted)."""

METHOD_LABELS = {
    "dp_argus": "DP + ARGUS (canonical view)",
    "dp_argus_features": "DP + ARGUS + learned features (end to end)",
    "dp_argus_learned_camera": "DP + ARGUS, learned canonical camera",
    "dp_none": "DP (raw cameras)",
    "dp_kyc": "DP + KYC (Plücker rays, relative actions)",
    "dp_kyc_absolute": "DP + KYC rays, absolute actions (diagnosis)",
    "dp_argus_vggt": "DP + ARGUS from RGB only (benchmark VGGT)",
    "dp_vista_depth": "DP + vista_depth (oracle-depth view augmentation)",
    "dda_argus": "3D Diffuser Actor on ARGUS's cloud",
    "dda_none": "3D Diffuser Actor on sensor depth",
}


@dataclass(frozen=True)
class Cell:
    task: str
    regime: str
    method: str
    seed: int
    path: Path
    result: EvalResult


def load_cells(results_dir: str | Path) -> list[Cell]:
    """Every cell file under ``results_dir`` (layout of :func:`cell_path`); other files are ignored."""
    root = Path(results_dir)
    if not root.is_dir():
        raise ValueError(f"results_dir must be a directory of study results; got {str(root)!r}")
    cells = []
    for p in sorted(root.glob("*/*/*/seed*.json")):
        m = _SEED_FILE.match(p.name)
        if m is None:
            continue
        method, regime, task = p.parent.name, p.parent.parent.name, p.parent.parent.parent.name
        cells.append(Cell(task, regime, method, int(m.group(1)), p, EvalResult.load(p)))
    return cells


def _method_key(m: str) -> tuple[int, str]:
    return (METHOD_ORDER.index(m) if m in METHOD_ORDER else len(METHOD_ORDER), m)


@dataclass(frozen=True)
class Row:
    """One method in one (task, regime): success rates (%) per region, averaged over its seeds."""

    method: str
    seeds: tuple[int, ...]
    rates: dict[str, float]           # region -> mean over seeds (%)
    seed_se: dict[str, float]         # region -> s.e. over seeds (%), or the binomial s.e. with one seed
    mean: float                       # mean over the five regions (%)
    mean_se: float                    # s.e. of that mean over the regions (%)
    episodes: int                     # layouts per region per seed
    train_minutes: float | None
    steps: int | None


def _rows(cells: Sequence[Cell]) -> list[Row]:
    by_method: dict[str, list[Cell]] = {}
    for c in cells:
        by_method.setdefault(c.method, []).append(c)
    rows = []
    for m in sorted(by_method, key=_method_key):
        cs = sorted(by_method[m], key=lambda c: c.seed)
        regions = [r for r in ("fixed", *REGIONS) if all(r in c.result.successes for c in cs)]
        rates, se = {}, {}
        for r in regions:
            per_seed = np.array([c.result.rates()[r] for c in cs])
            rates[r] = float(per_seed.mean())
            if len(cs) > 1:
                se[r] = float(per_seed.std(ddof=1) / math.sqrt(len(cs)))
            else:  # one seed: the binomial standard error of the rate over its layouts
                n, p = cs[0].result.episodes_per_region, per_seed[0] / 100
                se[r] = float(100 * math.sqrt(p * (1 - p) / n))
        five = np.array([rates[r] for r in REGIONS if r in rates])
        mins = [c.result.timing.get("train_seconds") for c in cs]
        steps = {c.result.timing.get("step") for c in cs}
        rows.append(Row(
            m, tuple(c.seed for c in cs), rates, se, float(five.mean()) if len(five) else float("nan"),
            float(five.std(ddof=1) / math.sqrt(len(five))) if len(five) > 1 else 0.0,
            int(cs[0].result.episodes_per_region),
            float(np.mean(mins)) / 60 if all(v is not None for v in mins) else None,
            steps.pop() if len(steps) == 1 else None,
        ))
    return rows


def study_markdown(cells: Sequence[Cell], chart: str | None = None) -> str:
    """``docs/results.md``: one table per (task, regime), the paper's layout, from the cell files."""
    if not cells:
        raise ValueError("cells must hold at least one study result; got none (run python -m study.grid)")
    lines = ["# Results: the viewpoint study", "",
             "Generated by `python -m study.report study` from the files under `results/<task>/<regime>/<method>/`; "
             "do not edit by hand. Successes out of the layouts per region, averaged over the seeds listed; the mean is "
             "over the five regions (a)-(e) with its standard error over regions; `training cameras` is the fixed "
             "regime's own camera pair (a diagnostic, not in the mean). Protocol: `docs/cpu_recipe.md`.", ""]
    if chart:
        lines += [f"![success per region]({chart})", ""]
    for task in sorted({c.task for c in cells}):
        for regime in sorted({c.regime for c in cells if c.task == task}):
            sub = [c for c in cells if c.task == task and c.regime == regime]
            rows = _rows(sub)
            lines += [f"## {task}, {regime} regime", ""]
            has_fixed = any("fixed" in r.rates for r in rows)
            head = "| method | seeds | " + ("training cameras | " if has_fixed else "") + \
                " | ".join(f"({r})" for r in REGIONS) + " | mean ± s.e. (%) | training |"
            lines += [head, "|---|---|" + ("---:|" if has_fixed else "") + "---:|" * len(REGIONS) + "---:|---:|"]
            for r in rows:
                k = r.episodes
                fmt = (lambda reg: f"{round(r.rates[reg] * k / 100, 1):g}/{k}" if reg in r.rates else "–")  # noqa: E731
                cells_txt = ([fmt("fixed")] if has_fixed else []) + [fmt(reg) for reg in REGIONS]
                train = []
                if r.steps is not None:
                    train.append(f"{r.steps} steps")
                if r.train_minutes is not None:
                    train.append(f"{r.train_minutes:.0f} min")
                lines.append(f"| {METHOD_LABELS.get(r.method, r.method)} | {','.join(map(str, r.seeds))} | "
                             + " | ".join(cells_txt) + f" | {r.mean:.0f} ± {r.mean_se:.0f} | {', '.join(train) or '–'} |")
            lines.append("")
    lines += ["## Files", ""]
    for c in cells:
        t = c.result.timing or {}
        bits = [b for b in (t.get("machine"), f"commit {str(t['commit'])[:10]}" if t.get("commit") else None,
                            f"config {t['config_hash']}" if t.get("config_hash") else None) if b]
        lines.append(f"- `{c.path.as_posix()}`" + (f": {', '.join(bits)}" if bits else ""))
    return "\n".join(lines) + "\n"


def _save(fig, out: str | Path, tight: bool = True) -> Path:
    import matplotlib.pyplot as plt

    if tight:
        fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def study_figure(cells: Sequence[Cell], out: str | Path) -> Path:
    """Bar chart: success per region (a)-(e) and the mean, one bar per method, one panel per (task, regime)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(c.task, c.regime) for c in cells})
    if not panels:
        raise ValueError("cells must hold at least one study result; got none")
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 3.9), squeeze=False)
    groups = [*REGIONS, "mean"]
    colour = {m: f"C{i}" for i, m in enumerate(sorted({c.method for c in cells}, key=_method_key))}  # same in every panel
    for ax, (task, regime) in zip(axes[0], panels):
        rows = _rows([c for c in cells if (c.task, c.regime) == (task, regime)])
        w = 0.8 / max(len(rows), 1)
        for i, r in enumerate(rows):
            vals = [r.rates.get(g, np.nan) for g in REGIONS] + [r.mean]
            errs = [r.seed_se.get(g, 0.0) for g in REGIONS] + [r.mean_se]
            x = np.arange(len(groups)) + (i - (len(rows) - 1) / 2) * w
            ax.bar(x, vals, w, yerr=errs, capsize=2, color=colour[r.method], label=METHOD_LABELS.get(r.method, r.method))
        ax.set_xticks(np.arange(len(groups)), [f"({g})" if g != "mean" else "mean" for g in groups])
        ax.set_ylim(0, 105)
        ax.set_ylabel("success (%)")
        ax.set_title(f"{task}, {regime} regime")
        ax.grid(axis="y", alpha=0.3)
    handles = {}
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return _save(fig, out, tight=False)


_CURVE_FILE = re.compile(r"^seed(\d+)_step(\d+)\.json$")


def load_curves(results_dir: str | Path) -> dict[tuple[str, str, str], list[tuple[float, float, int]]]:
    """Learning curves from ``<task>/<regime>/<method>/curve/seed<S>_step<N>.json``:
    ``{(task, regime, method): [(dataset passes, mean success % over the regions, step), ...]}``, seeds averaged."""
    pts: dict[tuple[str, str, str], dict[int, list[tuple[float, float]]]] = {}
    for p in sorted(Path(results_dir).glob("*/*/*/curve/seed*_step*.json")):
        m = _CURVE_FILE.match(p.name)
        if m is None:
            continue
        r = EvalResult.load(p)
        method, regime, task = p.parent.parent.name, p.parent.parent.parent.name, p.parent.parent.parent.parent.name
        passes = (r.timing or {}).get("passes")
        if passes is None:
            continue
        pts.setdefault((task, regime, method), {}).setdefault(int(m.group(2)), []).append((float(passes), r.mean()))
    return {k: [(float(np.mean([a for a, _ in v])), float(np.mean([b for _, b in v])), s) for s, v in sorted(d.items())]
            for k, d in sorted(pts.items())}


def passes_to(curve: Sequence[tuple[float, float, int]], threshold: float) -> float | None:
    """Dataset passes at which a curve first reaches ``threshold`` % (linear between checkpoints), or None."""
    prev = (0.0, 0.0)
    for x, y, _ in curve:
        if y >= threshold:
            x0, y0 = prev
            return x0 + (threshold - y0) / (y - y0) * (x - x0) if y > y0 else x
        prev = (x, y)
    return None


def speedup(curves: Mapping[tuple[str, str, str], Sequence[tuple[float, float, int]]], key: tuple[str, str, str],
            threshold: float, reference: str = "dp_argus") -> tuple[float, bool] | None:
    """How many times fewer dataset passes ``reference`` needs than ``key``'s method to reach ``threshold`` %
    (the paper's "4-6x faster"), as ``(ratio, exact)``; ``exact`` False: ``key`` never reached it, the ratio is
    the lower bound its last checkpoint gives. None: no reference curve in the panel, or the reference never
    reaches the threshold."""
    ref = curves.get((key[0], key[1], reference))
    if ref is None or key[2] == reference or (r := passes_to(ref, threshold)) is None or r <= 0:
        return None
    o = passes_to(curves[key], threshold)
    return (o / r, True) if o is not None else (curves[key][-1][0] / r, False)


def curves_figure(curves: Mapping[tuple[str, str, str], Sequence[tuple[float, float, int]]], out: str | Path) -> Path:
    """Success (mean over the regions) vs dataset passes, one line per method, one panel per (task, regime)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(t, r) for t, r, _ in curves})
    if not panels:
        raise ValueError("curves must hold at least one learning curve; got none")
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.4), squeeze=False)
    for ax, (task, regime) in zip(axes[0], panels):
        for (t, r, m), pts in sorted(curves.items(), key=lambda kv: _method_key(kv[0][2])):
            if (t, r) == (task, regime):
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=METHOD_LABELS.get(m, m))
        for th in (80, 90):
            ax.axhline(th, color="grey", lw=0.6, ls="--")
        ax.set_xlabel("dataset passes")
        ax.set_ylabel("success, mean of (a)-(e) (%)")
        ax.set_ylim(0, 105)
        ax.set_title(f"{task}, {regime} regime")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    return _save(fig, out)


def curves_markdown(curves: Mapping[tuple[str, str, str], Sequence[tuple[float, float, int]]], chart: str | None) -> str:
    lines = ["## Learning curves", "",
             "Success (mean over the five regions, reported seeds) at the checkpoints kept during training "
             "(`python -m study.grid curves`); dataset passes = samples seen / frames in the dataset.", ""]
    if chart:
        lines += [f"![success vs dataset passes]({chart})", ""]
    lines += ["| task, regime | method | points (passes: success %) | passes to 80% | passes to 90% | ARGUS faster, to 80% (paper: 4-6x) |",
              "|---|---|---|---:|---:|---:|"]
    fmt = lambda v: "not reached" if v is None else f"{v:.1f}"  # noqa: E731

    def fast(key: tuple[str, str, str]) -> str:
        s = speedup(curves, key, 80)
        return "–" if s is None else f"{s[0]:.1f}x" if s[1] else f"> {s[0]:.1f}x (not reached)"

    for (t, r, m), pts in sorted(curves.items(), key=lambda kv: (kv[0][0], kv[0][1], _method_key(kv[0][2]))):
        pp = ", ".join(f"{x:.1f}: {y:.0f}" for x, y, _ in pts)
        lines.append(f"| {t}, {r} | {METHOD_LABELS.get(m, m)} | {pp} | {fmt(passes_to(pts, 80))} | {fmt(passes_to(pts, 90))} "
                     f"| {fast((t, r, m))} |")
    return "\n".join(lines) + "\n"


_DEMOS = re.compile(r"^(.+)-(\d+)demos$")


@functools.lru_cache(maxsize=1)
def _recipe_demos() -> int | None:
    """Demonstrations of the study's recipe (``experiment=cpu``), for cell files written before they recorded
    ``train_demos`` (every such cell trained on that recipe's dataset)."""
    path = Path(__file__).resolve().parents[2] / "configs" / "experiment" / "cpu.yaml"
    if not path.is_file():
        return None
    from omegaconf import OmegaConf

    return int(OmegaConf.load(path).dataset.generate.episodes)


def demos_points(cells: Sequence[Cell]) -> dict[tuple[str, str, str], list[tuple[int, float, float]]]:
    """Success vs demonstrations: ``{(task, regime, method): [(demos, mean %, s.e. %), ...]}`` from the cells
    of ``<regime>-<N>demos`` plus the regime's own cell (its demonstration count from the results file);
    only groups with two or more sizes."""
    groups: dict[tuple[str, str, str], dict[int, list[Cell]]] = {}
    for c in cells:
        m = _DEMOS.match(c.regime)
        base, n = (m.group(1), int(m.group(2))) if m else (c.regime, (c.result.timing or {}).get("train_demos") or _recipe_demos())
        if n is None:
            continue
        groups.setdefault((c.task, base, c.method), {}).setdefault(int(n), []).append(c)
    out = {}
    for key, by_n in sorted(groups.items()):
        if len(by_n) < 2:
            continue
        pts = []
        for n, cs in sorted(by_n.items()):
            r = _rows(cs)[0]
            pts.append((n, r.mean, r.mean_se))
        out[key] = pts
    return out


def demos_figure(points: Mapping[tuple[str, str, str], Sequence[tuple[int, float, float]]], out: str | Path) -> Path:
    """Mean success over the regions vs the number of demonstrations, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(t, r) for t, r, _ in points})
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.4), squeeze=False)
    for ax, (task, regime) in zip(axes[0], panels):
        for (t, r, m), pts in sorted(points.items(), key=lambda kv: _method_key(kv[0][2])):
            if (t, r) == (task, regime):
                ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts], marker="o", capsize=2,
                            label=METHOD_LABELS.get(m, m))
        ax.set_xscale("log")
        ns = sorted({p[0] for (t, r, _), pts in points.items() if (t, r) == (task, regime) for p in pts})
        ax.set_xticks(ns, [str(n) for n in ns])  # the counts themselves, not powers of ten
        ax.minorticks_off()
        ax.set_xlabel("demonstrations")
        ax.set_ylabel("success, mean of (a)-(e) (%)")
        ax.set_ylim(0, 105)
        ax.set_title(f"{task}, {regime} regime")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, out)


README_START, README_END = "<!-- study:start (python -m study.report study) -->", "<!-- study:end -->"


def headline_markdown(cells: Sequence[Cell], details: str = "docs/results.md") -> str:
    """The README's table: mean success over the five regions (+- s.e.), methods x (task, regime)."""
    cells = [c for c in cells if not _DEMOS.match(c.regime)]  # demonstration-count cells: docs/results.md only
    cols = sorted({(c.task, c.regime) for c in cells})
    by = {col: {r.method: r for r in _rows([c for c in cells if (c.task, c.regime) == col])} for col in cols}
    methods = sorted({m for rows in by.values() for m in rows}, key=_method_key)
    lines = ["| method | " + " | ".join(f"{t}, {g}" for t, g in cols) + " |", "|---|" + "---:|" * len(cols)]
    for m in methods:
        vals = [f"{by[col][m].mean:.0f} ± {by[col][m].mean_se:.0f} % ({len(by[col][m].seeds)} seed{'s' * (len(by[col][m].seeds) > 1)})"
                if m in by[col] else "–" for col in cols]
        lines.append(f"| {METHOD_LABELS.get(m, m)} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + f"\n\nMean success over the five camera regions (a)-(e), 10 layouts each; per region: [{details}]({details})."


def study_report(results_dir: str | Path = "results", out: str | Path = "docs/results.md",
                 readme: str | Path | None = None) -> tuple[Path, Path]:
    """Write ``out`` (markdown) and ``<out stem>.png`` (the chart) from the cell files in ``results_dir``;
    with ``readme``, also replace its block between :data:`README_START` and :data:`README_END`."""
    cells = load_cells(results_dir)
    if not cells:
        raise ValueError(f"results_dir {str(results_dir)!r} holds no cell files <task>/<regime>/<method>/seed<S>.json")
    out = Path(out)
    png = study_figure(cells, out.with_suffix(".png"))
    md = study_markdown(cells, chart=png.name)
    curves = load_curves(results_dir)
    if curves:
        cpng = curves_figure(curves, out.with_name(out.stem + "_curves.png"))
        md += "\n" + curves_markdown(curves, cpng.name)
    demos = demos_points(cells)
    if demos:
        dpng = demos_figure(demos, out.with_name(out.stem + "_demos.png"))
        md += "\n## Success vs demonstrations\n\n" + f"![success vs demonstrations]({dpng.name})\n\n"
        md += "| task, regime | method | demonstrations: success % |\n|---|---|---|\n" + "".join(
            f"| {t}, {r} | {METHOD_LABELS.get(m, m)} | " + ", ".join(f"{n}: {y:.0f} ± {e:.0f}" for n, y, e in pts) + " |\n"
            for (t, r, m), pts in demos.items())
    recs = sorted((Path(results_dir) / "vggt_bench").glob("*.json"))
    if recs:
        committed = committed_sha256()  # 25 MB hashed once, not per file
        md += "\n## RGB only: the benchmark's VGGT against sensor depth\n\n" + "\n".join(
            reconstruction_markdown(r, committed) for r in recs)
    atomic_write_text(md, out)
    if readme is not None:
        text = Path(readme).read_text()
        if README_START not in text or README_END not in text:
            raise ValueError(f"readme {str(readme)!r} must hold the markers {README_START!r} and {README_END!r}")
        head, rest = text.split(README_START, 1)
        _, tail = rest.split(README_END, 1)
        block = f"{README_START}\n{headline_markdown(cells, out.as_posix())}\n\n![success per region]({png.as_posix()})\n{README_END}"
        atomic_write_text(head + block + tail, readme)
    return out, png


COMMITTED_VGGT = Path(__file__).resolve().parents[2] / "checkpoints" / "vggt_bench" / "model.safetensors"


def committed_sha256(path: Path = COMMITTED_VGGT) -> str | None:
    """sha256 of the committed benchmark VGGT (``checkpoints/vggt_bench``), None when absent."""
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def reconstruction_markdown(path: str | Path, committed: str | None = None) -> str:
    """The RGB-only backend against sensor depth (:mod:`study.reconstruction_eval`'s JSON) as markdown;
    ``committed``: the sha256 of the committed checkpoint (the file whose model it is says so)."""
    d = json.loads(Path(path).read_text())
    t = d.get("targets", {})
    model = d.get("model", {})
    mark = " **This is the committed `checkpoints/vggt_bench`.**" if committed and d.get("sha256") == committed else ""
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
    for a, r in d["results"].items():
        best = r.get("view_depth_abs_rel_median_scaled")
        lines.append(f"| {a} | {r['canonical_depth_abs_rel']:.3f} | {r['canonical_psnr_db']:.1f} | {100 * r['coverage_ratio']:.0f}% "
                     f"| {100 * r['coverage_ratio_min_region']:.0f}% | {r['view_depth_abs_rel_median']:.3f} "
                     f"| {'–' if best is None else f'{best:.3f}'} "
                     f"| {r['view_scale_error_median']:.3f} | {r['rotation_error_deg_median']:.1f} "
                     f"| {r['translation_dir_error_deg_median']:.1f} |")
    if "pair" in d["results"]:  # equation 1: its scale is only as good as the predicted relative pose
        lines += ["", "Equation 1's scale error by the predicted relative rotation's error (pair alignment; per bin the "
                  "median over samples of the mean scale error of a sample's views, and the number of samples):", "", scale_by_rotation_markdown(d["results"]["pair"])]
    first = next(iter(d["results"]))
    lines += ["", f"Per task and region ({first}): canonical depth AbsRel / PSNR dB / coverage.", "",
              "| task | " + " | ".join(f"({r})" for r in REGIONS) + " |", "|---|" + "---:|" * len(REGIONS)]
    for task, regs in d["results"][first]["per_task_region"].items():
        lines.append(f"| {task} | " + " | ".join(
            f"{regs[r]['depth_abs_rel']:.3f} / {regs[r]['psnr_db']:.1f} / {100 * regs[r]['coverage_ratio']:.0f}%" for r in REGIONS) + " |")
    return "\n".join(lines) + "\n"


ROTATION_BINS_DEG = (0.0, 3.0, 6.0, 10.0, 20.0, 180.0)


def scale_by_rotation_markdown(result: Mapping[str, Any], bins: Sequence[float] = ROTATION_BINS_DEG) -> str:
    """A one-row table: per bin of the relative rotation error (deg), the median over its samples of
    each sample's mean view scale error, and how many samples, from one alignment's ``per_task_region`` (:mod:`study.reconstruction_eval`)."""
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


def report(paths: Sequence[str]) -> str:
    """Markdown table of the results files, then one line per file with what produced it."""
    if not paths:
        raise ValueError("paths must name at least one results.json; got none")
    results = [EvalResult.load(p) for p in paths]
    for p, r in zip(paths, results):  # a row per file, named by it (files of one method differ in version / seed)
        r.method = Path(p).stem
    lines = [markdown_table(results), ""]
    for p, r in zip(paths, results):
        t = r.timing or {}
        what = [f"{r.task}"]
        if t.get("step") is not None:
            what.append(f"step {t['step']}")
        if t.get("train_seconds"):
            what.append(f"trained {t['train_seconds'] / 60:.1f} min")
        if t.get("env_steps_per_s"):
            what.append(f"eval {t['env_steps_per_s']:.1f} env steps/s x {t.get('num_envs')} envs")
        if t.get("machine"):
            what.append(str(t["machine"]))
        lines.append(f"- `{p}`: " + ", ".join(what))
    return "\n".join(lines)


def camera_offset_deg(cameras: Sequence[Mapping[str, Sequence[float]]]) -> float:
    """How far an episode's camera pair is from the ``fixed`` regime's: the larger of the two cameras'
    angles (degrees) between its viewing ray (eye -> target) and that of the fixed camera it replaces."""
    from argus_bench.tabletop.cameras import FIXED_POSES

    out = 0.0
    for cam, ref in zip(cameras, FIXED_POSES):
        a = np.asarray(cam["target"], float) - np.asarray(cam["eye"], float)
        b = np.asarray(ref.target, float) - np.asarray(ref.eye, float)
        c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
        out = max(out, math.degrees(math.acos(max(-1.0, min(1.0, c)))))
    return out


def offset_table(paths: Sequence[str], edges: Sequence[float] = (0, 5, 10, 15, 20, 30, 60, 180)) -> str:
    """Success vs the cameras' offset from the fixed regime's pair (:func:`camera_offset_deg`), over the
    episodes of the results files: how fast a policy trained at two fixed cameras degrades as they move."""
    rows = []
    for p in paths:
        r = EvalResult.load(p)
        eps = [e for e in r.episodes if e.get("cameras")]
        if not eps:
            raise ValueError(f"paths: {p} holds no per-episode cameras (written by an older evaluate_policy?)")
        off = np.array([camera_offset_deg(e["cameras"]) for e in eps])
        ok = np.array([bool(e["success"]) for e in eps])
        cells = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (off >= lo) & (off < hi)
            cells.append(f"{int(ok[sel].sum())}/{int(sel.sum())}" if sel.any() else "–")
        rows.append(f"| {Path(p).parent.name if Path(p).name.startswith('seed') else Path(p).stem} | " + " | ".join(cells) + " |")
    head = "| results | " + " | ".join(f"{lo:g}-{hi:g} deg" for lo, hi in zip(edges[:-1], edges[1:])) + " |"
    return "\n".join([head, "|---|" + "---:|" * (len(edges) - 1), *rows])


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)

    def body() -> None:
        if args and args[0] == "offsets":
            print(offset_table(args[1:]))
        elif args and args[0] == "study":
            kv = parse_kv(args[1:], {"results_dir": "results", "out": "docs/results.md", "readme": "README.md"})
            md, png = study_report(kv["results_dir"], kv["out"], kv["readme"] or None)
            print(f"wrote {md} and {png}")
        else:
            print(report(args))

    return run(body)

if __name__ == "__main__":
    sys.exit(main())
