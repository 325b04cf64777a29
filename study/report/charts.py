"""The study's figures (matplotlib, headless): success per region, learning curves, success vs demonstrations,
success under faults.
One panel per (task, regime); a method keeps its colour and its table label (:func:`study.rows.label`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from argus_bench.tabletop.cameras import REGIONS
from study.report.cells import BENCHMARK_LABELS, Cell, Curves, is_demos_regime, summarise
from study.rows import label, order_key
from study.rows import rows as study_rows

__all__ = ["PANELS_PER_ROW", "curves_figure", "demos_figure", "faults_figure", "study_figure"]

PANELS_PER_ROW = 4


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: str | Path, tight: bool = True) -> Path:
    if tight:
        fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    _pyplot().close(fig)
    return out


def study_figure(cells: Sequence[Cell], out: str | Path) -> Path:
    """Bar chart: success per region (a)-(e) and the mean, one bar per method, one panel per (task, regime),
    at most :data:`PANELS_PER_ROW` panels a row, benchmark by benchmark; the rows with ``chart: false``
    (ablations, diagnoses) and the demonstration-count cells are left to the tables and their own figure."""
    plt = _pyplot()
    order = {b: i for i, b in enumerate(BENCHMARK_LABELS)}
    cells = [c for c in cells if not is_demos_regime(c.regime) and (c.method not in study_rows() or study_rows()[c.method].chart)]
    keyed = {(c.task, c.regime): c.benchmark for c in cells}  # demonstration counts: demos_figure; ablations: tables
    regime_order = {"fixed": 0, "diverse": 1}
    panels = sorted(keyed, key=lambda p: (order.get(keyed[p], len(order)), keyed[p], p[0], regime_order.get(p[1], 2), p[1]))
    if not panels:
        raise ValueError("cells must hold at least one study result outside the demonstration-count cells; got none")
    fig, axes, nrows = _grid(plt, len(panels), 3.5)
    groups = [*REGIONS, "mean"]
    colour = _colours(plt, [c.method for c in cells])
    for ax, (task, regime) in zip(axes.flat, panels):
        rows = summarise([c for c in cells if (c.task, c.regime) == (task, regime)])
        w = 0.8 / max(len(rows), 1)
        for i, r in enumerate(rows):
            vals = [r.rates.get(g, np.nan) for g in REGIONS] + [r.mean]
            se = [r.seed_se.get(g, 0.0) for g in REGIONS]  # per region: s.e.; the mean: its 95% interval
            lo, hi = r.mean_ci if not np.isnan(r.mean_ci[0]) else (r.mean - r.mean_se, r.mean + r.mean_se)
            errs = np.array([[*se, max(r.mean - lo, 0.0)], [*se, max(hi - r.mean, 0.0)]])
            x = np.arange(len(groups)) + (i - (len(rows) - 1) / 2) * w
            ax.bar(x, vals, w, yerr=errs, capsize=2, color=colour[r.method], label=label(r.method))
        ax.set_xticks(np.arange(len(groups)), [f"({g})" if g != "mean" else "mean" for g in groups])
        ax.set_ylim(0, 105)
        ax.set_ylabel("success (%)")
        bench = "Meta-World " if keyed[(task, regime)] == "metaworld" else ""
        ax.set_title(f"{bench}{task}, {regime} regime", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    return _legend_below(fig, axes, nrows, out)


def _colours(plt, methods: Sequence[str]) -> dict[str, tuple]:
    # one colour per method in every panel and figure, and distinct: the default cycle has 10, the study more rows
    methods = sorted(set(methods), key=order_key)
    palette = plt.get_cmap("tab10" if len(methods) <= 10 else "tab20").colors
    return {m: palette[i % len(palette)] for i, m in enumerate(methods)}


def _grid(plt, n: int, height: float):
    """``n`` panels, at most :data:`PANELS_PER_ROW` a row (unused axes off): ``fig, axes, nrows``."""
    ncols = min(PANELS_PER_ROW, n)
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, height * nrows + 0.5), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, axes, nrows


def _legend_below(fig, axes, nrows: int, out: str | Path, fontsize: float = 8) -> Path:
    """One legend for the figure, under the panels (never over an axis), then save."""
    handles = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    width, inch = fig.get_size_inches()
    per = (0.6 + 0.065 * max((len(k) for k in handles), default=1)) * fontsize / 8  # inches a legend entry takes
    ncol = max(1, min(4, len(handles), int(width // per)))  # no label runs off the page
    rows = -(-len(handles) // ncol)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=ncol, fontsize=fontsize, frameon=False)
    fig.tight_layout(rect=(0, min(0.45, (0.2 + 0.18 * rows * fontsize / 8) / inch), 1, 1))
    return _save(fig, out, tight=False)


def curves_figure(curves: Curves, out: str | Path, training: Curves | None = None) -> Path:
    """Success (mean over the regions) vs dataset passes, one line per method, one panel per (task, regime);
    ``training``: the success at the fixed regime's own cameras, dashed in the method's colour."""
    plt = _pyplot()
    panels = sorted({(t, r) for t, r, _ in curves})
    if not panels:
        raise ValueError("curves must hold at least one learning curve; got none")
    fig, axes, nrows = _grid(plt, len(panels), 3.2)
    colour = _colours(plt, [m for _, _, m in curves])
    for ax, (task, regime) in zip(axes.flat, panels):
        for (t, r, m), pts in sorted(curves.items(), key=lambda kv: order_key(kv[0][2])):
            if (t, r) == (task, regime):
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", color=colour[m], label=label(m))
                if training and (tr := training.get((t, r, m))):
                    ax.plot([p[0] for p in tr], [p[1] for p in tr], marker="x", ls="--", color=colour[m],
                            label=f"{label(m)}, training cameras")
        for th in (80, 90):
            ax.axhline(th, color="grey", lw=0.6, ls="--")
        ax.set_xlabel("dataset passes")
        ax.set_ylabel("success (%)")  # solid: mean of (a)-(e); dashed: the training cameras (the legend says)
        ax.set_ylim(0, 105)
        ax.set_title(f"{task}, {regime} regime", fontsize=10)
        ax.grid(alpha=0.3)
    return _legend_below(fig, axes, nrows, out)


def demos_figure(points: Mapping[tuple[str, str, str], Sequence[tuple[int, float, float]]], out: str | Path) -> Path:
    """Mean success over the regions vs the number of demonstrations, one line per method."""
    plt = _pyplot()
    panels = sorted({(t, r) for t, r, _ in points})
    if not panels:
        raise ValueError("points must hold at least one success-vs-demonstrations curve; got none")
    fig, axes, nrows = _grid(plt, len(panels), 3.2)
    colour = _colours(plt, [m for _, _, m in points])
    for ax, (task, regime) in zip(axes.flat, panels):
        for (t, r, m), pts in sorted(points.items(), key=lambda kv: order_key(kv[0][2])):
            if (t, r) == (task, regime):
                ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts], marker="o", capsize=2,
                            color=colour[m], label=label(m))
        ax.set_xscale("log")
        ns = sorted({p[0] for (t, r, _), pts in points.items() if (t, r) == (task, regime) for p in pts})
        ax.set_xticks(ns, [str(n) for n in ns])  # the counts themselves, not powers of ten
        ax.minorticks_off()
        ax.set_xlabel("demonstrations")
        ax.set_ylabel("success, mean of (a)-(e) (%)")
        ax.set_ylim(0, 105)
        ax.set_title(f"{task}, {regime} regime", fontsize=10)
        ax.grid(alpha=0.3)
    return _legend_below(fig, axes, nrows, out)


def faults_figure(panels: Sequence[tuple[str, Mapping[str, Mapping[str, np.ndarray | None]]]], out: str | Path) -> Path:
    """Success vs fault level, one panel per (task, regime, fault), two panels a row (legible at README width), one line
    per method with its 95% band; the training cameras dashed in the method's colour where given.

    ``panels``: ``[(title, {method: {"levels": [L], "success": [L], "lo": [L], "hi": [L], "train": [L] or None}})]``, in %.
    """
    plt = _pyplot()
    if not panels:
        raise ValueError("panels must hold at least one fault panel; got none")
    ncols = min(2, len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.3 * ncols, 2.9 * nrows + 0.9), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.axis("off")
    colour = _colours(plt, [m for _, lines in panels for m in lines])
    dashed = False
    for ax, (title, lines) in zip(axes.flat, panels):
        for m in sorted(lines, key=order_key):
            d = lines[m]
            ax.plot(d["levels"], d["success"], marker="o", ms=3, color=colour[m], label=label(m))
            ax.fill_between(d["levels"], d["lo"], d["hi"], color=colour[m], alpha=0.15, lw=0)
            if d.get("train") is not None:
                ax.plot(d["levels"], d["train"], ls="--", lw=1, color=colour[m])
                dashed = True
        ax.set_xticks(sorted({int(x) for d in lines.values() for x in d["levels"]}))
        ax.set_xlabel("level (0 = clean)", fontsize=9)
        ax.set_ylabel("success (%)", fontsize=9)
        ax.set_ylim(0, 105)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    if dashed:  # one legend entry for the dashed lines, in grey (the method's colour says whose)
        axes.flat[0].plot([], [], ls="--", color="grey", label="training cameras (fixed regime)")
    return _legend_below(fig, axes, nrows, out, fontsize=10)  # shown at README width: larger than the others' 8 pt
