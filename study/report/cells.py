"""The study's result files and what the tables are made of.

Layout (written by ``train.py final_eval`` / ``python -m study run``; :func:`runner.closed_loop.cell_path`)::

    <results_dir>/<task>/<regime>/<method>/seed<S>.json                 a cell: one trained head, evaluated
    <results_dir>/<task>/<regime>/<method>/curve/seed<S>_step<N>.json   a learning-curve point (kept checkpoint)
    <results_dir>/<task>/<regime>-<N>demos/<method>/seed<S>.json        a cell on a dataset of N demonstrations
    <results_dir>/metaworld/<task>/...                                  the same files for a Meta-World task

(the tabletop's tasks at the top level, other benchmarks' under their name: :func:`study.paths.benchmark_dir`);
the protocol's sealed cells have the same layout under ``<results_dir>/sealed/`` (:func:`study.protocol.family_dir`).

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
from statistics import NormalDist

import numpy as np

from argus_bench import BENCHMARK_TASKS
from argus_bench.evaluate import LAYOUTS, EvalResult
from argus_bench.tabletop.cameras import REGIONS
from study.paths import cell_path, config_dir
from study.protocol import family_dir
from study.rows import order_key

__all__ = ["BENCHMARK_LABELS", "Cell", "Curves", "MethodRow", "cell_path", "demos_points", "is_demos_regime", "load_cells", "load_curves",
           "mean_interval", "passes_to", "speedup", "success_at", "summarise"]

_SEED_FILE = re.compile(r"^seed(\d+)\.json$")
_CURVE_FILE = re.compile(r"^seed(\d+)_step(\d+)\.json$")
_DEMOS = re.compile(r"^(.+)-(\d+)demos$")

BENCHMARK_LABELS = {"tabletop": "Tabletop (this project's MuJoCo benchmark)", "metaworld": "Meta-World v3"}
"""Section titles of the report, in its order."""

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
    benchmark: str = "tabletop"


def _benchmark_globs(root: Path, tail: str) -> list[tuple[str, Path]]:
    """``(benchmark, file)`` for every ``<task>/<tail>`` under ``root`` (the tabletop) and under
    ``root/<benchmark>/`` (the others); a top-level folder is a tabletop task only when it is neither a benchmark's
    nor a layout family's (``sealed``: :func:`load_cells` ``layouts=``)."""
    out = [("tabletop", p) for p in sorted(root.glob(f"*/{tail}"))
           if p.relative_to(root).parts[0] not in BENCHMARK_TASKS and p.relative_to(root).parts[0] not in LAYOUTS]
    for bench in BENCHMARK_TASKS:
        if bench != "tabletop":
            out += [(bench, p) for p in sorted((root / bench).glob(f"*/{tail}"))]
    return out


def load_cells(results_dir: str | Path, layouts: str | Sequence[str] = "shared") -> list[Cell]:
    """Every cell file under ``results_dir`` (layout above), every benchmark, of the layout families ``layouts`` (one
    or several; each family's folder: :func:`study.protocol.family_dir`); other files are ignored."""
    root = Path(results_dir)
    if not root.is_dir():
        raise ValueError(f"results_dir must be a directory of study results; got {str(root)!r}")
    if not isinstance(layouts, str):
        return [c for fam in layouts for c in load_cells(root, fam)]
    root = root / family_dir(layouts)
    cells = []
    for bench, p in _benchmark_globs(root, "*/*/seed*.json"):
        m = _SEED_FILE.match(p.name)
        if m is None:
            continue
        method, regime, task = p.parent.name, p.parent.parent.name, p.parent.parent.parent.name
        cells.append(Cell(task, regime, method, int(m.group(1)), p, EvalResult.load(p), bench))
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
    mean_ci: tuple[float, float] = (float("nan"), float("nan"))  # 95% interval over seeds and layouts (%): mean_interval
    seed_means: tuple[float, ...] = ()  # each seed's own mean over (a)-(e) (%), in the order of ``seeds``


BOOTSTRAP_DRAWS = 4000


def mean_interval(successes: np.ndarray, episodes: int, level: float = 0.95, draws: int = BOOTSTRAP_DRAWS,
                  seed: int = 0) -> tuple[float, float]:
    """The ``level`` interval (%) of the mean success over seeds and regions, counting layouts and seeds.

    Args:
        successes: ``(S, R)`` successes of S seeds (trained policies) in R regions, out of ``episodes`` layouts each.
        episodes: layouts per region per seed.

    A Wilson score interval of the mean ``p`` at its effective number of episodes (Korn & Graubard's design-effect
    interval for clustered proportions): ``n_eff = p (1 - p) / v``, where ``v`` is the variance of the mean under a
    two-level bootstrap (resample the seeds with replacement, then each drawn seed's layouts per region, a binomial
    draw at its observed rate; fixed generator seed, so the report is reproducible), capped at the ``S * R *
    episodes`` episodes actually run. Seeds that disagree make ``v`` large and the interval wide; where the bootstrap
    cannot see layout noise (a region at 0/10 or 10/10 resamples to itself), the cap leaves the pooled count's Wilson
    interval, so one seed's interval is never narrower than its S * R * episodes coin flips allow (11/50 with every
    other region at 0 or 10 of 10: 13-35%, where the bare bootstrap said 20-26), and 0/50 or 50/50 is no certainty.
    """
    s = np.asarray(successes, dtype=float)
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"successes must be a non-empty (seeds, regions) array; got shape {s.shape}")
    if episodes < 1 or (s < 0).any() or (s > episodes).any():
        raise ValueError(f"successes must lie in [0, episodes={episodes}] with episodes >= 1; got {s.tolist()}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1); got {level}")
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, s.shape[0], size=(draws, s.shape[0]))               # (D, S) resampled seeds
    drawn = s[pick]                                                               # (D, S, R)
    means = rng.binomial(episodes, drawn / episodes).mean(axis=(1, 2)) / episodes  # (D,) layouts resampled
    p, v, n = float(s.mean() / episodes), float(means.var()), s.size * episodes
    n_eff = n if v <= 0.0 else min(n, p * (1.0 - p) / v)
    z = NormalDist().inv_cdf((1.0 + level) / 2.0)
    centre = (p + z * z / (2 * n_eff)) / (1 + z * z / n_eff)
    half = z / (1 + z * z / n_eff) * math.sqrt(p * (1 - p) / n_eff + z * z / (4 * n_eff * n_eff))
    lo = 0.0 if p == 0.0 else max(0.0, centre - half)
    hi = 1.0 if p == 1.0 else min(1.0, centre + half)
    return float(100 * lo), float(100 * hi)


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
        k = int(cs[0].result.episodes_per_region)
        in_five = [r for r in REGIONS if r in rates]
        ci = mean_interval(np.array([[c.result.successes[r] for r in in_five] for c in cs]), k) \
            if in_five and all(c.result.episodes_per_region == k for c in cs) else (float("nan"), float("nan"))
        seed_means = tuple(float(np.mean([c.result.rates()[r] for r in in_five])) for c in cs) if in_five else ()
        mins = [c.result.timing.get("train_seconds") for c in cs]
        steps = {c.result.timing.get("step") for c in cs}
        rows.append(MethodRow(
            m, tuple(c.seed for c in cs), rates, se, float(five.mean()) if len(five) else float("nan"),
            float(five.std(ddof=1) / math.sqrt(len(five))) if len(five) > 1 else 0.0,
            int(cs[0].result.episodes_per_region),
            float(np.mean(mins)) / 60 if all(v is not None for v in mins) else None,
            steps.pop() if len(steps) == 1 else None, ci, seed_means,
        ))
    return rows


def load_curves(results_dir: str | Path, cameras: str = "regions") -> dict[tuple[str, str, str], list[tuple[float, float, int]]]:
    """Learning curves from ``<task>/<regime>/<method>/curve/seed<S>_step<N>.json`` (:data:`Curves`), seeds averaged.

    ``cameras``: ``"regions"``, the mean over (a)-(e); ``"training"``, the success at the fixed regime's own cameras
    (points evaluated there only: the paper's passes-to-80% where the baseline does learn)."""
    if cameras not in ("regions", "training"):
        raise ValueError(f"cameras must be 'regions' or 'training'; got {cameras!r}")
    pts: dict[tuple[str, str, str], dict[int, list[tuple[float, float]]]] = {}
    for _, p in _benchmark_globs(Path(results_dir), "*/*/curve/seed*_step*.json"):
        m = _CURVE_FILE.match(p.name)
        if m is None:
            continue
        r = EvalResult.load(p)
        method, regime, task = p.parent.parent.name, p.parent.parent.parent.name, p.parent.parent.parent.parent.name
        passes = (r.timing or {}).get("passes")
        has = ("fixed" in r.successes) if cameras == "training" else any(g in r.successes for g in REGIONS)
        if passes is None or not has:  # a point scored at the training cameras only is no (a)-(e) point
            continue
        y = r.rates()["fixed"] if cameras == "training" else r.mean()
        pts.setdefault((task, regime, method), {}).setdefault(int(m.group(2)), []).append((float(passes), y))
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


def success_at(curve: Sequence[tuple[float, float, int]], passes: float) -> float | None:
    """A curve's success at ``passes`` (linear between checkpoints, 0 % at 0 passes); None past its last point."""
    prev = (0.0, 0.0)
    for x, y, _ in curve:
        if passes <= x:
            x0, y0 = prev
            return y0 + (passes - x0) / (x - x0) * (y - y0) if x > x0 else y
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
