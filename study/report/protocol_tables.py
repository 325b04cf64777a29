"""The protocol section of ``docs/results.md``: the headline tables, from protocol cells only (:mod:`study.protocol`).

First screen: one summary table per benchmark and regime (rows by method, with what each reads; the training
cameras, the mean over (a)-(e), the mean over (b)-(e), each with its 95% interval, and the paired difference from
DP + ARGUS), then the verdicts against the goals (read from the intervals, never from the point), the per-task tables
and the files. Intervals: :mod:`study.report.intervals` (a crossed bootstrap over seeds and layouts).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from argus_bench.tabletop.cameras import REGIONS
from study.protocol import Protocol
from study.report.cells import BENCHMARK_LABELS, Cell
from study.report.intervals import REPLICATES, RNG_SEED, crossed_bootstrap, episode_array, percentile_interval
from study.report.tables import GOALS, NOVEL_REGIONS, RATIO_FLOOR, RATIO_GOAL
from study.rows import label, order_key, reads_label

__all__ = ["BASELINE", "Panel", "REFERENCE", "REGIME_NOTES", "build_panels", "protocol_markdown", "summaries_markdown", "verdict"]

REFERENCE, BASELINE = "dp_argus", "dp_none"
"""The method every other is paired against, and plain DP (the goal's ratio)."""

REGIME_NOTES = {
    "fixed": "Fixed regime: trained at one camera pair (the training cameras column) and scored at viewpoints it never "
             "saw, (a) near that pair to (e) far from it: it tests extrapolation to viewpoints never seen.",
    "diverse": "Diverse regime: trained on demonstrations seen from many viewpoints across the regions: it tests learning "
               "from many viewpoints; success is reported against the training passes it took too (the passes column; "
               "success against passes: the learning curves, under Exploratory). Its training cameras column is the fixed "
               "regime's pair, one viewpoint among those it trained on.",
}
"""One sentence per regime on what it tests (above its summary table)."""

_ORDER = ("fixed", *REGIONS)


@dataclass(frozen=True)
class Panel:
    """One (benchmark, task, regime) of protocol cells: per method its seeds, observed and resampled rates."""

    benchmark: str
    task: str
    regime: str
    regions: tuple[str, ...]
    seeds: dict[str, tuple[int, ...]]
    point: dict[str, np.ndarray]      # method -> [R] observed rates (fractions)
    reps: dict[str, np.ndarray]       # method -> [B, R] crossed-bootstrap rates
    passes: dict[str, float | None]   # method -> mean dataset passes over its seeds
    cells: tuple[Cell, ...]

    @property
    def methods(self) -> list[str]:
        return sorted(self.point, key=order_key)

    def stat(self, method: str, which: str, reps: bool = False) -> np.ndarray | float | None:
        """``train`` (the training cameras), ``mean`` ((a)-(e)) or ``novel`` ((b)-(e)) of ``method``: a float, or its
        ``[B]`` replicates; None when a region it needs was not scored."""
        cols = {"train": ("fixed",), "mean": tuple(REGIONS), "novel": NOVEL_REGIONS}[which]
        if method not in self.point or any(c not in self.regions for c in cols):
            return None
        idx = [self.regions.index(c) for c in cols]
        x = self.reps[method] if reps else self.point[method]
        return x[..., idx].mean(-1) if reps else float(x[idx].mean())


def build_panels(cells: Sequence[Cell], protocol: Protocol, rng: np.random.Generator | None = None,
                 replicates: int = REPLICATES) -> list[Panel]:
    """The protocol cells grouped by (benchmark, task, regime), each group bootstrapped once, in the report's order
    (one generator through all of them: groups get independent draws, the report the same numbers every time)."""
    rng = np.random.default_rng(RNG_SEED) if rng is None else rng
    regions = tuple(r for r in _ORDER if r in protocol.regions)
    groups: dict[tuple[str, str, str], list[Cell]] = {}
    for c in cells:
        groups.setdefault((c.benchmark, c.task, c.regime), []).append(c)
    bench_order = {b: i for i, b in enumerate(BENCHMARK_LABELS)}
    panels = []
    for (bench, task, regime) in sorted(groups, key=lambda g: (bench_order.get(g[0], len(bench_order)), g[0], g[1], _regime_key(g[2]))):
        by: dict[str, list[Cell]] = {}
        for c in groups[bench, task, regime]:
            by.setdefault(c.method, []).append(c)
        arms, seeds, passes = {}, {}, {}
        for m, cs in by.items():
            cs = sorted(cs, key=lambda c: c.seed)
            seeds[m] = tuple(c.seed for c in cs)
            arms[m] = np.stack([episode_array(c.result.episodes, regions, protocol.episodes_per_region) for c in cs])
            p = [(c.result.timing or {}).get("passes") for c in cs]
            passes[m] = float(np.mean(p)) if all(v is not None for v in p) else None
        reps = crossed_bootstrap(arms, seeds, shared_layouts=protocol.layouts == "shared", rng=rng, replicates=replicates)
        panels.append(Panel(bench, task, regime, regions, seeds, {m: a.mean(axis=(0, 2)) for m, a in arms.items()}, reps,
                            passes, tuple(groups[bench, task, regime])))
    return panels


def _regime_key(regime: str) -> tuple[int, str]:
    return ({"fixed": 0, "diverse": 1}.get(regime, 2), regime)


def _fmt(point: float | None, reps: np.ndarray | None) -> str:
    """``74% [68–80]`` (percent) or "–"."""
    if point is None or reps is None:
        return "–"
    lo, hi = percentile_interval(reps)
    return f"{100 * point:.0f}% [{100 * lo:.0f}–{100 * hi:.0f}]"


def _diff(point: float | None, reps: np.ndarray | None) -> str:
    """A paired difference in points: ``-12 [-20, -4]``."""
    if point is None or reps is None:
        return "–"
    lo, hi = percentile_interval(reps)
    return f"{100 * point:+.0f} [{100 * lo:+.0f}, {100 * hi:+.0f}]"


def _pooled(panels: Sequence[Panel], method: str, which: str, minus: str | None = None) -> tuple[float | None, np.ndarray | None]:
    """The mean over ``panels`` (tasks) of ``method``'s statistic and of its replicates (each task's own draws), minus
    ``minus``'s on the same tasks and replicates (a paired difference); only tasks where every method named has it."""
    keep = [p for p in panels if p.stat(method, which) is not None and (minus is None or p.stat(minus, which) is not None)]
    if not keep:
        return None, None
    pt = np.mean([p.stat(method, which) - (p.stat(minus, which) if minus else 0.0) for p in keep])
    rp = np.mean([p.stat(method, which, True) - (p.stat(minus, which, True) if minus else 0.0) for p in keep], axis=0)
    return float(pt), rp


def summary_table(panels: Sequence[Panel]) -> list[str]:
    """One (benchmark, regime)'s summary over its tasks: rows by method."""
    methods = sorted({m for p in panels for m in p.point}, key=order_key)
    lines = [f"| method (reads) | tasks | seeds | training cameras | (a)-(e) mean | (b)-(e) | (b)-(e) ÷ plain DP "
             f"| (a)-(e) − {label(REFERENCE)} | passes |", "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for m in methods:
        have = [p for p in panels if m in p.point]
        seeds = {p.seeds[m] for p in have}
        passes = [p.passes[m] for p in have if p.passes[m] is not None]
        diff = "–" if m == REFERENCE else _diff(*_pooled(panels, m, "mean", REFERENCE))
        lines.append(f"| {reads_label(m)} | {len(have)} | {','.join(map(str, seeds.pop())) if len(seeds) == 1 else 'per task'} | "
                     f"{_fmt(*_pooled(panels, m, 'train'))} | {_fmt(*_pooled(panels, m, 'mean'))} | "
                     f"{_fmt(*_pooled(panels, m, 'novel'))} | {_ratio(panels, m)} | {diff} | "
                     f"{f'{np.mean(passes):.0f}' if passes else '–'} |")
    return lines + [""]


def _ratio(panels: Sequence[Panel], method: str) -> str:
    """``method``'s (b)-(e) success over plain DP's on the tasks both ran, paired per replicate: ``3.1x [2.2–4.5]``;
    "DP at 0" where a replicate of plain DP's is 0 (no ratio: the difference column and the verdicts say it)."""
    if method == BASELINE:
        return "–"
    both = [p for p in panels if p.stat(method, "novel") is not None and p.stat(BASELINE, "novel") is not None]
    if not both:
        return "–"
    a, ra = _pooled(both, method, "novel")
    b, rb = _pooled(both, BASELINE, "novel")
    if (rb <= 0).any():
        return f"DP at {100 * b:.0f}%: –"
    lo, hi = percentile_interval(ra / rb)
    return f"{a / b:.1f}x [{lo:.1f}–{hi:.1f}]"


def task_table(p: Panel) -> list[str]:
    """One (task, regime): methods x (training cameras,) (a)-(e), the two means and the difference from DP + ARGUS."""
    reg = [r for r in p.regions if r in REGIONS]
    has_fixed = "fixed" in p.regions
    lines = [f"| method (reads) | seeds | {'training cameras | ' if has_fixed else ''}" + " | ".join(f"({r})" for r in reg)
             + f" | (a)-(e) mean | (b)-(e) | (a)-(e) − {label(REFERENCE)} |",
             "|---|---|" + "---:|" * (len(reg) + has_fixed + 3)]
    for m in p.methods:
        rates = [f"{100 * p.point[m][p.regions.index(r)]:.0f}%" for r in reg]
        train = [_fmt(p.stat(m, "train"), p.stat(m, "train", True))] if has_fixed else []
        diff = "–" if m == REFERENCE or REFERENCE not in p.point else _diff(
            p.stat(m, "mean") - p.stat(REFERENCE, "mean"), p.stat(m, "mean", True) - p.stat(REFERENCE, "mean", True))
        lines.append(f"| {reads_label(m)} | {','.join(map(str, p.seeds[m]))} | " + " | ".join(train + rates)
                     + f" | {_fmt(p.stat(m, 'mean'), p.stat(m, 'mean', True))} | {_fmt(p.stat(m, 'novel'), p.stat(m, 'novel', True))} | {diff} |")
    return lines + [""]


def _side(lo: float, hi: float, goal: float) -> str:
    """met (the whole interval at or above the goal), missed (wholly under it) or open (it spans the goal)."""
    return "met" if lo >= goal else "missed" if hi < goal else "open"


def verdict(p: Panel, goal: float) -> tuple[str, str, str]:
    """(mean part, comparison part, verdict) of one (task, regime) against ``goal`` (%) and the ratio goal, read from
    the intervals. Where plain DP's (b)-(e) success is at or under :data:`RATIO_FLOOR` % or a replicate of it reaches 0
    (the ratio has no interval), the paired difference DP + ARGUS - DP over (b)-(e) is judged instead: met when its
    whole interval is above 0."""
    if REFERENCE not in p.point:
        return "–", "–", f"{label(REFERENCE)} not run"
    lo, hi = percentile_interval(p.stat(REFERENCE, "mean", True))
    mean_part = _side(100 * lo, 100 * hi, goal)
    mean_txt = f"{_fmt(p.stat(REFERENCE, 'mean'), p.stat(REFERENCE, 'mean', True))}: {mean_part}"
    a, b = p.stat(REFERENCE, "novel"), p.stat(BASELINE, "novel")
    if a is None or b is None:
        return mean_txt, f"{label(BASELINE)} not run", "open" if mean_part != "missed" else "missed"
    ra, rb = p.stat(REFERENCE, "novel", True), p.stat(BASELINE, "novel", True)
    if 100 * b <= RATIO_FLOOR or (rb <= 0).any():
        dlo, dhi = percentile_interval(ra - rb)
        cmp_part = "met" if dlo > 0 else "missed" if dhi <= 0 else "open"
        cmp_txt = f"paired difference (DP at {100 * b:.0f}%) {_diff(a - b, ra - rb)}: {cmp_part}"
    else:
        ratio = ra / rb
        rlo, rhi = percentile_interval(ratio)
        cmp_part = _side(rlo, rhi, RATIO_GOAL)
        cmp_txt = f"ratio {a / b:.1f}x [{rlo:.1f}–{rhi:.1f}]: {cmp_part}"
    parts = {mean_part, cmp_part}
    return mean_txt, cmp_txt, "missed" if "missed" in parts else "open" if "open" in parts else "met"


def verdicts_table(panels: Sequence[Panel], goals: dict[str, float]) -> list[str]:
    lines = [f"{label(REFERENCE)}'s mean over (a)-(e) at least " + ", ".join(f"{v:.0f}% ({k})" for k, v in goals.items())
             + f", and over (b)-(e) at least {RATIO_GOAL:g}x plain DP (where plain DP is at or under {RATIO_FLOOR:g}% there, or "
             "a replicate of it is 0: better than plain DP, the paired difference). A part is met when its whole 95% interval "
             "clears the goal, missed when it lies wholly short of it, open otherwise.", "",
             "| task | regime | (a)-(e) mean [95%]: goal | (b)-(e) against plain DP [95%] | verdict |", "|---|---|---|---|---|"]
    for p in panels:
        if p.regime in goals:
            m, c, v = verdict(p, goals[p.regime])
            lines.append(f"| {p.task} | {p.regime} | {m} (goal {goals[p.regime]:.0f}%) | {c} | {v} |")
    return lines + [""]


def summaries_markdown(cells: Sequence[Cell], protocol: Protocol, replicates: int = REPLICATES) -> str:
    """The first screen alone (the README's headline once protocol cells exist): one summary table per benchmark and
    regime, the same numbers as ``docs/results.md`` (the same generator seed and order)."""
    panels = build_panels(cells, protocol, replicates=replicates)
    out = []
    for bench in dict.fromkeys(p.benchmark for p in panels):
        for regime in sorted({p.regime for p in panels if p.benchmark == bench}, key=_regime_key):
            out += [f"**{BENCHMARK_LABELS.get(bench, bench)}, {regime} regime** (protocol cells)", ""]
            out += summary_table([p for p in panels if p.benchmark == bench and p.regime == regime])
    return "\n".join(out).rstrip("\n")


def protocol_markdown(cells: Sequence[Cell], protocol: Protocol | None, replicates: int = REPLICATES) -> list[str]:
    """The lines of the protocol section (``## Protocol``): one line when there are no protocol cells."""
    lines = ["## Protocol", ""]
    where = f"`{protocol.path.name if protocol and protocol.path else 'configs/study/protocol.yaml'}`"
    if not cells:
        return lines + [f"No protocol cells yet (sealed layouts, the protocol's recipe, a clean training commit: {where}, "
                        "`python -m study run layouts=sealed`); every result below is exploratory.", ""]
    if protocol is None:
        raise ValueError("protocol must be given with protocol cells (the file they were selected against); got None")
    lines += [f"Cells that meet the protocol ({where}): scored on the sealed layouts, {protocol.episodes_per_region} per "
              "region, the training cameras and (a)-(e); trained on the protocol's recipe with no other override, from one "
              "clean commit. Success with its 95% interval; differences in points, paired on the same layouts.", ""]
    panels = build_panels(cells, protocol, replicates=replicates)
    benches = list(dict.fromkeys(p.benchmark for p in panels))
    for bench in benches:
        bp = [p for p in panels if p.benchmark == bench]
        for regime in sorted({p.regime for p in bp}, key=_regime_key):
            lines += [f"### {BENCHMARK_LABELS.get(bench, bench)}, {regime} regime", ""]
            lines += ([REGIME_NOTES[regime], ""] if regime in REGIME_NOTES else [])
            lines += summary_table([p for p in bp if p.regime == regime])
    for bench in benches:
        if bench in GOALS:
            lines += [f"### {BENCHMARK_LABELS.get(bench, bench)}: against the goal", ""]
            lines += verdicts_table([p for p in panels if p.benchmark == bench], dict(GOALS[bench]))
    lines += ["### Per task", ""]
    for p in panels:
        lines += [f"#### {p.task}, {p.regime} regime{'' if len(benches) == 1 else f' ({BENCHMARK_LABELS.get(p.benchmark, p.benchmark)})'}", ""]
        lines += task_table(p)
    lines += ["### Protocol files", ""]
    for p in panels:
        for c in sorted(p.cells, key=lambda c: (order_key(c.method), c.seed)):
            t = c.result.timing or {}
            lines.append(f"- `{c.path.as_posix()}`: {t.get('machine', '–')}, commit {str(t.get('commit'))[:10]}, "
                         f"recipe {(t.get('recipe') or {}).get('experiment')}, config {t.get('config_hash')}")
    return lines + [""]
