"""The study's result files and what the tables are made of.

Layout (written by ``train.py final_eval`` / ``python -m study run``; :func:`policies.evaluation.cell_path`)::

    <results_dir>/<task>/<regime>/<method>/seed<S>.json                 a cell: one trained head, evaluated
    <results_dir>/<task>/<regime>/<method>/curve/seed<S>_step<N>.json   a learning-curve point (kept checkpoint)
    <results_dir>/<task>/<regime>-<N>demos/<method>/seed<S>.json        a cell on a dataset of N demonstrations

:func:`summarise` averages a method's cells over seeds (the rows of every table and chart); the curve and
demonstration-count helpers turn the other two kinds of file into points.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from argus_bench.evaluate import EvalResult
from argus_bench.tabletop.cameras import REGIONS
from policies.evaluation import cell_path
from study.paths import config_dir
from study.rows import order_key

__all__ = ["Cell", "Curves", "MethodRow", "cell_path", "demos_points", "is_demos_regime", "load_cells", "load_curves",
           "passes_to", "speedup", "summarise"]

_SEED_FILE = re.compile(r"^seed(\d+)\.json$")
_CURVE_FILE = re.compile(r"^seed(\d+)_step(\d+)\.json$")
_DEMOS = re.compile(r"^(.+)-(\d+)demos$")

Curves = Mapping[tuple[str, str, str], Sequence[tuple[float, float, int]]]
"""``{(task, regime, method): [(dataset passes, mean success %, step), ...]}`` (:func:`load_curves`)."""


@dataclass(frozen=True)
class Cell:
    """One cell file: a (task, regime, method, seed) and its evaluation."""

    task: str
    regime: str
    method: str
    seed: int
    path: Path
    result: EvalResult


def load_cells(results_dir: str | Path) -> list[Cell]:
    """Every cell file under ``results_dir`` (layout above); other files are ignored."""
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


def is_demos_regime(regime: str) -> bool:
    """``fixed-50demos``: a demonstration-count cell (the efficiency curve), not a regime of the headline table."""
    return _DEMOS.match(regime) is not None


@dataclass(frozen=True)
class MethodRow:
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


def summarise(cells: Sequence[Cell]) -> list[MethodRow]:
    """The cells of one (task, regime) -> one row per method, in table order (:func:`study.rows.order_key`)."""
    by_method: dict[str, list[Cell]] = {}
    for c in cells:
        by_method.setdefault(c.method, []).append(c)
    rows = []
    for m in sorted(by_method, key=order_key):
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
        rows.append(MethodRow(
            m, tuple(c.seed for c in cs), rates, se, float(five.mean()) if len(five) else float("nan"),
            float(five.std(ddof=1) / math.sqrt(len(five))) if len(five) > 1 else 0.0,
            int(cs[0].result.episodes_per_region),
            float(np.mean(mins)) / 60 if all(v is not None for v in mins) else None,
            steps.pop() if len(steps) == 1 else None,
        ))
    return rows


def load_curves(results_dir: str | Path) -> dict[tuple[str, str, str], list[tuple[float, float, int]]]:
    """Learning curves from ``<task>/<regime>/<method>/curve/seed<S>_step<N>.json`` (:data:`Curves`), seeds averaged."""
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


def speedup(curves: Curves, key: tuple[str, str, str], threshold: float, reference: str = "dp_argus") -> tuple[float, bool] | None:
    """How many times fewer dataset passes ``reference`` needs than ``key``'s method to reach ``threshold`` %
    (the paper's "4-6x faster"), as ``(ratio, exact)``; ``exact`` False: ``key`` never reached it, the ratio is
    the lower bound its last checkpoint gives. None: no reference curve in the panel, or the reference never
    reaches the threshold."""
    ref = curves.get((key[0], key[1], reference))
    if ref is None or key[2] == reference or (r := passes_to(ref, threshold)) is None or r <= 0:
        return None
    o = passes_to(curves[key], threshold)
    return (o / r, True) if o is not None else (curves[key][-1][0] / r, False)


@functools.lru_cache(maxsize=1)
def _recipe_demos() -> int | None:
    """Demonstrations of the study's recipe (``experiment=cpu``), for cell files written before they recorded
    ``train_demos`` (every such cell trained on that recipe's dataset)."""
    path = config_dir() / "experiment" / "cpu.yaml"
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
            r = summarise(cs)[0]
            pts.append((n, r.mean, r.mean_se))
        out[key] = pts
    return out
