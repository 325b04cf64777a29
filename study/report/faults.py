"""The Faults section of ``docs/results.md``, from the fault sweep's files only (``results/faults/``, :mod:`study.faults`).

Per (benchmark, task, regime) every method's files are bootstrapped together (:func:`study.report.intervals.crossed_bootstrap`:
trained seeds and layouts resampled jointly, layouts per region as the sealed family has them): a fault's run and the
clean run (``none_0.json``) of the same seeds are two arms of one draw, so RETENTION, success under the fault over clean
success on the same checkpoints and layouts, is paired replicate by replicate, and so are the differences between
methods. The goals are judged on retention's point estimate over the paired episodes, the interval beside it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from argus_bench.evaluate import EVAL_CAMERAS, EvalResult
from argus_bench.faults import FAULTS
from argus_bench.tabletop.cameras import REGIONS
from study.paths import FAULTS_DIR, fault_levels
from study.report.cells import BENCHMARK_LABELS, _benchmark_globs
from study.report.charts import faults_figure
from study.report.intervals import REPLICATES, RNG_SEED, crossed_bootstrap, episode_array, percentile_interval
from study.rows import label, order_key

__all__ = ["CLEAN", "FAULT_GOALS", "FaultFile", "FaultPanel", "build_fault_panels", "faults_markdown", "level_label",
           "load_fault_files"]

CLEAN = ("none", 0)
"""The clean run: ``none_0.json``."""

REFERENCE, ROBUST = "dp_argus", "dp_argus_robust"

FAULT_GOALS = (("extrinsic", 2, 0.90), ("extrinsic", 3, 0.70), ("depth", 1, 0.90), ("dropout", 2, 0.50))
"""The issue's goals: DP + ARGUS keeps at least this share of its clean success under (fault, level) (configs/fault/)."""

GOAL_CELLS = ("tabletop", "pick_place")
"""Where the goals are judged: the tabletop's pick_place, every regime swept (both), pooled over their episodes."""

TITLES = {"extrinsic": "a bumped camera (extrinsic error)", "intrinsic": "focal-length error (intrinsics)",
          "depth": "a structured-light depth sensor (RealSense D435)", "dropout": "a lost camera (dropout)"}

_FILE = re.compile(r"^([a-z]+)_(\d+)\.json$")
_SEED = re.compile(r"^seed(\d+)$")
_ORDER = tuple(EVAL_CAMERAS)  # the training cameras, then (a)-(e)


def level_label(fault: str, severity: Mapping[str, Any] | None) -> str:
    """A level's parameters in words: ``1 cm, 1°``, ``focal ±3%``, ``noise ×2, holes 2%``, ``one camera out 100%``."""
    s = dict(severity or {})
    if not s:
        return "clean"
    try:
        if fault == "extrinsic":
            return f"{s['translation_cm']:g} cm, {s['rotation_deg']:g}°"
        if fault == "intrinsic":
            return f"focal ±{100 * s['delta']:g}%"
        if fault == "depth":
            return f"noise ×{s['noise']:g}, holes {100 * s['holes']:g}%"
        if fault == "dropout":
            return f"one camera out {100 * s['fraction']:g}%"
    except (KeyError, TypeError, ValueError):
        pass
    return ", ".join(f"{k} {v}" for k, v in s.items())


@dataclass(frozen=True)
class FaultFile:
    """One sweep file: a sealed cell's checkpoint under ``fault`` at ``level`` (``none``, 0: clean)."""

    benchmark: str
    task: str
    regime: str
    method: str
    seed: int
    fault: str
    level: int
    path: Path
    result: EvalResult
    complete: bool  # every (region, k) has a result, every final state is finite


def _complete(result: EvalResult) -> bool:
    regions = [r for r in _ORDER if r in result.successes]
    try:
        episode_array(result.episodes, regions, int(result.episodes_per_region))
    except (ValueError, KeyError, TypeError):
        return False
    return bool(regions) and all(math.isfinite(float(x)) for e in result.episodes for x in e.get("final_state", ()))


def load_fault_files(results_dir: str | Path) -> list[FaultFile]:
    """Every ``<results_dir>/faults/[<benchmark>/]<task>/<regime>/<method>/seed<S>/<fault>_<level>.json`` (none: ``[]``).
    ValueError naming the file when what it records is not what its name says."""
    root = Path(results_dir) / FAULTS_DIR
    if not root.is_dir():
        return []
    out = []
    for bench, p in _benchmark_globs(root, "*/*/seed*/*.json"):
        m, s = _FILE.match(p.name), _SEED.match(p.parent.name)
        if m is None or s is None or m.group(1) not in FAULTS:
            continue
        res = EvalResult.load(p)
        fault, level = m.group(1), int(m.group(2))
        rec = res.fault or {}
        if (rec.get("name"), int(rec.get("level", -1))) != (fault, level) or (fault == "none") != (level == 0):
            raise ValueError(f"{p}: a fault file must record the fault and level its name says ({fault}, {level}); got {rec}")
        method, regime, task = p.parent.parent.name, p.parent.parent.parent.name, p.parent.parent.parent.parent.name
        out.append(FaultFile(bench, task, regime, method, int(s.group(1)), fault, level, p, res, _complete(res)))
    return out


@dataclass(frozen=True)
class FaultPanel:
    """One (benchmark, task, regime): per (method, fault, level) the seeds with both that run and the clean run, and
    per arm ``(method, fault, level, side)`` (side ``f``: the run, ``c``: the clean run of the same seeds) the observed
    ``[R]`` and resampled ``[B, R]`` success rates (fractions)."""

    benchmark: str
    task: str
    regime: str
    regions: tuple[str, ...]
    layouts: int
    seeds: dict[tuple[str, str, int], tuple[int, ...]]
    point: dict[tuple[str, str, int, str], np.ndarray]
    reps: dict[tuple[str, str, int, str], np.ndarray]
    severity: dict[tuple[str, int], Any]

    @property
    def methods(self) -> list[str]:
        return sorted({m for m, _, _ in self.seeds}, key=order_key)

    def has(self, method: str, fault: str, level: int) -> bool:
        return (method, fault, level) in self.seeds

    def success(self, method: str, fault: str, level: int, which: str = "mean", side: str = "f", reps: bool = False):
        """``mean`` ((a)-(e)) or ``train`` (the training cameras) of an arm: a float or ``[B]``; None when not scored."""
        cols = tuple(REGIONS) if which == "mean" else ("fixed",)
        key = (method, fault, level, side)
        if key not in self.point or any(c not in self.regions for c in cols):
            return None
        idx = [self.regions.index(c) for c in cols]
        return self.reps[key][:, idx].mean(-1) if reps else float(self.point[key][idx].mean())

    def episodes(self, method: str, fault: str, level: int) -> int:
        """Paired episodes of (a)-(e) behind a retention: seeds x five regions x layouts."""
        return len(self.seeds[method, fault, level]) * len(REGIONS) * self.layouts


def build_fault_panels(files: Sequence[FaultFile], rng: np.random.Generator | None = None,
                       replicates: int = REPLICATES) -> list[FaultPanel]:
    """The complete files grouped by (benchmark, task, regime), each group one crossed bootstrap (layouts per region:
    the sealed family), in the report's order, one generator through them all (the same numbers every time)."""
    rng = np.random.default_rng(RNG_SEED) if rng is None else rng
    groups: dict[tuple[str, str, str], list[FaultFile]] = {}
    for f in files:
        if f.complete:
            groups.setdefault((f.benchmark, f.task, f.regime), []).append(f)
    bench_order = {b: i for i, b in enumerate(BENCHMARK_LABELS)}
    panels = []
    for key in sorted(groups, key=lambda g: (bench_order.get(g[0], len(bench_order)), g[0], g[1], {"fixed": 0, "diverse": 1}.get(g[2], 2), g[2])):
        fs = groups[key]
        layouts = {int(f.result.episodes_per_region) for f in fs}
        regions = [tuple(r for r in _ORDER if r in f.result.successes) for f in fs]
        if len(layouts) != 1 or len(set(regions)) != 1:
            raise ValueError(f"fault files of {'/'.join(key)} must share their layouts per region and regions; got "
                             f"{sorted(layouts)} layouts, regions {sorted(set(regions))}")
        K, R = layouts.pop(), regions[0]
        runs = {(f.method, f.fault, f.level, f.seed): f for f in fs}
        arms, seed_keys, seeds, severity = {}, {}, {}, {}
        for (m, fault, level) in sorted({k[:3] for k in runs}, key=lambda k: (order_key(k[0]), k[1], k[2])):
            ss = tuple(sorted(s for (mm, ff, ll, s) in runs if (mm, ff, ll) == (m, fault, level) and (m, *CLEAN, s) in runs))
            if not ss:
                continue  # no clean run of these seeds: nothing to retain against
            seeds[m, fault, level] = ss
            severity[fault, level] = runs[m, fault, level, ss[0]].result.fault.get("severity")
            for side, (ff, ll) in (("f", (fault, level)), ("c", CLEAN)):
                arms[m, fault, level, side] = np.stack([episode_array(runs[m, ff, ll, s].result.episodes, R, K) for s in ss])
                seed_keys[m, fault, level, side] = ss  # equal seeds: the same resampled seeds (the pairing)
        if not arms:
            continue
        reps = crossed_bootstrap(arms, seed_keys, shared_layouts=False, rng=rng, replicates=replicates)
        panels.append(FaultPanel(*key, R, K, seeds, {a: x.mean(axis=(0, 2)) for a, x in arms.items()}, reps, severity))
    return panels


def _pool(panels: Sequence[FaultPanel], method: str, fault: str, level: int, side: str = "f"):
    """Success over (a)-(e) pooled over ``panels`` (weighted by their paired episodes): (point, [B] reps), or None."""
    have = [p for p in panels if p.has(method, fault, level) and p.success(method, fault, level) is not None]
    if not have:
        return None
    w = np.array([p.episodes(method, fault, level) for p in have], float)
    pt = sum(wi * p.success(method, fault, level, side=side) for wi, p in zip(w, have)) / w.sum()
    rp = sum(wi * p.success(method, fault, level, side=side, reps=True) for wi, p in zip(w, have)) / w.sum()
    return float(pt), rp


def _retention(panels: Sequence[FaultPanel], method: str, fault: str, level: int):
    """(retention point, [B] paired replicates or None where a clean replicate is 0, paired episodes) or None."""
    f, c = _pool(panels, method, fault, level, "f"), _pool(panels, method, fault, level, "c")
    if f is None or c is None or c[0] <= 0:
        return None
    n = sum(p.episodes(method, fault, level) for p in panels if p.has(method, fault, level))
    return f[0] / c[0], (f[1] / c[1] if (c[1] > 0).all() else None), n


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _interval(reps: np.ndarray | None) -> str:
    if reps is None:
        return "[–]"
    lo, hi = percentile_interval(reps)
    return f"[{100 * lo:.0f}–{100 * hi:.0f}]"


def _kept(r) -> str:
    return "keeps –" if r is None else f"keeps {_pct(r[0])} {_interval(r[1])}"


def fault_table(panels: Sequence[FaultPanel], fault: str) -> list[str]:
    """One fault: a row per (task, regime, method), the clean success and, per level, success and retention."""
    levels = sorted({l for p in panels for (_, f, l) in p.seeds if f == fault and l > 0})
    if not levels:
        return []
    sev = {l: next(p.severity[fault, l] for p in panels if (fault, l) in p.severity) for l in levels}
    lines = [f"### {fault}: {TITLES.get(fault, fault)}", "",
             "| task, regime | method | seeds | clean | " + " | ".join(f"level {l} ({level_label(fault, sev[l])})" for l in levels) + " |",
             "|---|---|---|---:|" + "---:|" * len(levels)]
    for p in panels:
        for m in p.methods:
            if not any(p.has(m, fault, l) for l in levels):
                continue
            clean = (f"{_pct(p.success(m, *CLEAN))} {_interval(p.success(m, *CLEAN, reps=True))}"
                     if p.has(m, *CLEAN) and p.success(m, *CLEAN) is not None else "–")
            cells = [f"{_pct(s)} {_interval(p.success(m, fault, l, reps=True))}; {_kept(_retention([p], m, fault, l))}"
                     if p.has(m, fault, l) and (s := p.success(m, fault, l)) is not None else "–" for l in levels]
            seeds = sorted({s for l in levels if p.has(m, fault, l) for s in p.seeds[m, fault, l]})
            lines.append(f"| {p.task}, {p.regime} | {label(m)} | {','.join(map(str, seeds))} | {clean} | " + " | ".join(cells) + " |")
    return lines + [""]


def _diff(panels: Sequence[FaultPanel], a: str, b: str, fault: str, level: int) -> tuple[float, np.ndarray] | None:
    """``a``'s success over (a)-(e) minus ``b``'s, pooled and paired (same layouts, same resampled seeds)."""
    pa, pb = _pool(panels, a, fault, level), _pool(panels, b, fault, level)
    return None if pa is None or pb is None else (pa[0] - pb[0], pa[1] - pb[1])


def _fmt_diff(d: tuple[float, np.ndarray]) -> str:
    lo, hi = percentile_interval(d[1])
    return f"{100 * d[0]:+.0f} points [{100 * lo:+.0f}, {100 * hi:+.0f}]"


def goals_lines(panels: Sequence[FaultPanel], files: Sequence[FaultFile]) -> list[str]:
    """The issue's goals with their figures and verdicts (retention: its point estimate is judged, the interval beside)."""
    mine = [p for p in panels if (p.benchmark, p.task) == GOAL_CELLS]
    where = (f"{BENCHMARK_LABELS[GOAL_CELLS[0]].split(' (')[0]} {GOAL_CELLS[1]}, "
             f"{' + '.join(dict.fromkeys(p.regime for p in mine)) or 'no regime swept yet'}")
    lines = ["### Against the goals", "",
             f"Judged on {where}, over (a)-(e): retention's point estimate over the paired episodes (the 95% paired interval "
             "beside it, not judged).", ""]
    for fault, level, goal in FAULT_GOALS:
        sev = next((p.severity[fault, level] for p in mine if (fault, level) in p.severity), None)
        what = f"{label(REFERENCE)} keeps >= {_pct(goal)} under {fault} level {level}" + (f" ({level_label(fault, sev)})" if sev else "")
        r = _retention(mine, REFERENCE, fault, level)
        lines.append(f"- {what}: " + ("not run: **open**" if r is None else
                                     f"{_kept(r)} over {r[2]} paired episodes: **{'met' if r[0] >= goal else 'missed'}**"))
    clean = _diff(mine, ROBUST, REFERENCE, *CLEAN)
    under = [(f, l, _diff(mine, ROBUST, REFERENCE, f, l)) for f, l, _ in FAULT_GOALS]
    if clean is None or any(d is None for *_, d in under):
        lines.append(f"- {label(ROBUST)} no worse than {label(REFERENCE)} clean and better under the goals' faults: not run: **open**")
    else:
        ok = clean[0] >= 0 and all(d[0] > 0 for *_, d in under)
        lines.append(f"- {label(ROBUST)} no worse than {label(REFERENCE)} clean ({_fmt_diff(clean)}) and better under the goals' "
                     "faults (" + "; ".join(f"{f} {l}: {_fmt_diff(d)}" for f, l, d in under) + f"), success paired: "
                     f"**{'met' if ok else 'missed'}**")
    lines.append(crash_line(files))
    return lines + [""]


def crash_line(files: Sequence[FaultFile]) -> str:
    """No fault at any level crashes a row or yields a non-finite action: every file has every episode's result (a
    crash or a non-finite action, which the benchmark refuses, leaves no file), and every swept cell every level."""
    bad = [f for f in files if not f.complete]
    have = {(f.benchmark, f.task, f.regime, f.method, f.seed, f.fault, f.level) for f in files}
    want = [("none", 0)] + [(n, k) for n in FAULTS if n != "none" for k in range(1, fault_levels(n) + 1)]
    cells = sorted({h[:5] for h in have})
    absent = [(*c, *fl) for c in cells for fl in want if (*c, *fl) not in have]
    head = (f"- No fault at any level crashes a row or yields a non-finite action ({len(files)} files of {len(cells)} cells, "
            f"{sum(len(f.result.episodes) for f in files)} episodes)")
    if bad:
        return head + f": {len(bad)} file(s) lack an episode's result or hold a non-finite state (" + ", ".join(
            f"`{f.path.as_posix()}`" for f in bad[:5]) + "): **missed**"
    if absent:
        return head + f": every file complete; {len(absent)} (cell, fault, level) file(s) absent, not run yet or crashed " \
                      f"(the cell's faults.log), e.g. {'/'.join(map(str, absent[0][1:]))}: **open**"
    return head + ": every cell has every level, every episode a result: **met**"


def faults_markdown(results_dir: str | Path, chart: str | Path, replicates: int = REPLICATES) -> list[str]:
    """The lines of the Faults section; writes ``chart`` (PNG) when there are fault files. One line when there are none."""
    files = load_fault_files(results_dir)
    lines = ["## Faults", ""]
    if not files:
        return lines + [f"No fault files yet (`python -m study faults`, files under `{FAULTS_DIR}/` of the results).", ""]
    panels = build_fault_panels(files, replicates=replicates)
    K = sorted({p.layouts for p in panels})
    lines += [f"The protocol cells' last checkpoints under the faults of `configs/fault/` (`python -m study faults`, "
              f"{len(files)} files under `{(Path(results_dir) / FAULTS_DIR).as_posix()}/`), on the first "
              f"{', '.join(map(str, K))} sealed layouts per region, clean (`none_0.json`) and at every level. Success over "
              "(a)-(e) with its 95% interval; retention (keeps) = success under the fault / clean success of the same "
              "checkpoints on the same layouts, with its paired interval: the crossed bootstrap of the protocol tables "
              "(seeds and layouts resampled jointly, the same draw for the faulted and the clean run).", ""]
    if panels:
        png = faults_figure(_series(panels), chart)
        lines += [f"![success under faults]({Path(png).name})", "",
                  "Solid: success over (a)-(e) with its 95% band; dashed: the training cameras (fixed regime); level 0: clean.", ""]
    lines += goals_lines(panels, files)
    for fault in (f for f in FAULTS if f != "none"):
        lines += fault_table(panels, fault)
    return lines


def _series(panels: Sequence[FaultPanel]) -> list[tuple[str, dict[str, dict[str, np.ndarray]]]]:
    """Per (panel, fault): its title and per method the chart's arrays (levels, success, band, training cameras) in %."""
    out = []
    for p in panels:
        bench = "" if p.benchmark == "tabletop" else f"{BENCHMARK_LABELS.get(p.benchmark, p.benchmark).split(' (')[0]} "
        for fault in (f for f in FAULTS if f != "none"):
            lines = {}
            for m in p.methods:
                pts = [(0, (m, *CLEAN))] * p.has(m, *CLEAN) + [(l, (m, fault, l)) for (mm, f, l) in p.seeds if (mm, f) == (m, fault)]
                if len(pts) < 2:
                    continue
                pts.sort()
                ys = [p.success(*k) for _, k in pts]
                band = np.array([percentile_interval(p.success(*k, reps=True)) for _, k in pts])
                tr = [p.success(*k, which="train") for _, k in pts] if p.regime.startswith("fixed") else None
                lines[m] = {"levels": np.array([l for l, _ in pts]), "success": 100 * np.array(ys), "lo": 100 * band[:, 0],
                            "hi": 100 * band[:, 1], "train": None if tr is None or None in tr else 100 * np.array(tr)}
            if lines:
                out.append((f"{bench}{p.task}, {p.regime}: {fault}", lines))
    return out
