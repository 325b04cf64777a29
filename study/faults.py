"""The fault sweep (issue "The faults a real robot meets"): every level of every fault on each sealed cell's last checkpoint.

    python -m study faults [benchmark=tabletop|metaworld] [tasks=...] [regimes=...] [methods=...] [seeds=0,1,2]
        [faults=extrinsic,intrinsic,depth,dropout] [levels=<every level of each fault, and 0>] [runs_dir=outputs/study]
        [results_dir=results] [episodes_per_region=10] [jobs=1] [dry_run=true] [-- <more eval.py overrides>]

The protocol's ``sealed_runs.fault_sweep`` (``configs/study/protocol.yaml``): for each protocol cell (the sealed family's,
:class:`study.grid.StudyCell` with ``layouts="sealed"``, trained by ``python -m study run layouts=sealed``) its last
checkpoint, ``<runs_dir>/sealed/[metaworld/]<task>/<regime>/<method>/seed<S>/checkpoints/last.pt``, is evaluated by
``eval.py`` on the first ``episodes_per_region`` sealed layouts (k = 0..9) of the training cameras and the five regions,
once per (fault, level) (``fault=<name> fault.severity=<k>``, levels from ``configs/fault/<name>.yaml``'s ``severities``),
and once clean (level 0, ``fault=none``) on the same layouts: the file retention is measured against. Each writes

    <results_dir>/faults/[metaworld/]<task>/<regime>/<method>/seed<S>/<fault>_<level>.json    (none_0.json: the clean run)

eval.py's ``results.json`` (successes per region, every episode, the fault it met) with the cell's identity beside it
(``benchmark``, ``regime``, ``seed``, ``level``, ``severity``, ``checkpoint``; paths relative to the repository); commit
them: ``python -m study report`` makes the Faults section of ``docs/results.md`` from them.

Defaults: the issue's cells (:data:`FAULT_CELLS`): the tabletop's pick_place, both regimes, seeds 0-2, the rows dp_argus,
dp_argus_robust, dp_none, dp3 and dda_argus; on Meta-World pick-place-v3, fixed, dp_argus, dp_argus_robust, dp_none (a
default row with no ``configs/row/`` file yet is left out, with one line saying so). A (cell, fault, level) whose file
exists is skipped; a cell without its checkpoint is reported (one line) and skipped; an evaluation that fails (a fault
that crashes a row, or a non-finite action, which the benchmark refuses) is listed and leaves no file. ``levels=0,2``:
the clean run and level 2 of each fault named. ``dry_run=true`` prints the commands (``# -> <file>`` after each).
"""

from __future__ import annotations

import json
import logging
import shlex
import subprocess
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from argus.cli import HELP, parse_kv, run, to_bool, to_int, to_list
from argus.io import atomic_write_text
from argus_bench.evaluate import EVAL_CAMERAS, SEALED_EPISODES, portable_path
from argus_bench.faults import FAULTS
from study.grid import StudyCell, grid
from study.paths import eval_script, fault_levels, fault_path
from study.report.intervals import episode_array
from study.rows import rows

__all__ = ["CLEAN", "FAULT_CELLS", "SWEEP_FAULTS", "SWEEP_REGIONS", "FaultRun", "fault_cells", "main", "run_faults", "sweep"]

log = logging.getLogger("argus.study")

FAULT_CELLS: dict[str, dict[str, tuple[str, ...]]] = {
    "tabletop": {"tasks": ("pick_place",), "regimes": ("fixed", "diverse"),
                 "methods": ("dp_argus", "dp_argus_robust", "dp_none", "dp3", "dda_argus")},
    "metaworld": {"tasks": ("pick-place-v3",), "regimes": ("fixed",), "methods": ("dp_argus", "dp_argus_robust", "dp_none")},
}
"""The issue's cells per benchmark: what the sweep runs unless told ``tasks=``, ``regimes=``, ``methods=``."""

SWEEP_FAULTS = tuple(f for f in FAULTS if f != "none")
"""The faults of ``configs/fault/`` (every one but ``none``)."""

CLEAN = "none"
"""The clean run's name in its file (``none_0.json``): level 0, no fault."""

SWEEP_REGIONS = EVAL_CAMERAS
"""The training cameras (``fixed``) and the five regions: every cell is scored in all six."""

@dataclass(frozen=True)
class FaultRun:
    """One evaluation of the sweep: a sealed cell's last checkpoint under ``fault`` at ``level`` (``none``, 0: clean)."""

    cell: StudyCell
    fault: str
    level: int

    @property
    def name(self) -> str:
        return f"{self.fault}_{self.level}"

    def results_file(self, results_dir: str | Path) -> Path:
        """``<results_dir>/faults/[metaworld/]<task>/<regime>/<method>/seed<S>/<fault>_<level>.json``."""
        c = self.cell
        return fault_path(results_dir, c.task, c.label, c.method, c.seed, self.fault, self.level)

    def checkpoint(self, runs_dir: str | Path) -> Path:
        return self.cell.run_dir(runs_dir) / "checkpoints" / "last.pt"

    def eval_dir(self, runs_dir: str | Path) -> Path:
        """eval.py's run folder (its ``results.json``, before the sweep files it with the cell's identity)."""
        return self.cell.run_dir(runs_dir) / "eval_faults" / self.name

    def command(self, runs_dir: str | Path, episodes_per_region: int = 10, extra: Sequence[str] = ()) -> list[str]:
        c = self.cell
        return [sys.executable, str(eval_script()), f"checkpoint={self.checkpoint(runs_dir)}", f"env.layouts={c.layouts}",
                "env.seed=0", f"env.episodes_per_region={episodes_per_region}", f"env.regions=[{','.join(SWEEP_REGIONS)}]",
                f"fault={self.fault}", f"fault.severity={self.level}", f"method={c.method}", "env.videos_per_region=0",
                "progress=false", f"hydra.run.dir={self.eval_dir(runs_dir)}", *extra]

    def record(self, result: dict[str, Any], runs_dir: str | Path, episodes_per_region: int) -> dict[str, Any]:
        """eval.py's ``result`` with the cell's identity, checked: the fault and level asked for, every (region, k)
        scored (ValueError naming what differs)."""
        c, f = self.cell, result.get("fault") or {}
        if (f.get("name", CLEAN), int(f.get("level", 0))) != (self.fault, self.level):
            raise ValueError(f"results.json must record fault {self.fault} level {self.level}; got {f}")
        if int(result.get("episodes_per_region", -1)) != episodes_per_region:
            raise ValueError(f"results.json must hold {episodes_per_region} layouts per region; got {result.get('episodes_per_region')}")
        episode_array(result.get("episodes") or [], SWEEP_REGIONS, episodes_per_region)  # every episode has a result
        return {**result, "benchmark": c.benchmark, "regime": c.label, "seed": c.seed, "level": self.level,
                "severity": f.get("severity"), "checkpoint": portable_path(self.checkpoint(runs_dir))}


def fault_cells(benchmark: str = "tabletop", tasks: Sequence[str] = (), regimes: Sequence[str] = (), methods: Sequence[str] = (),
                seeds: Sequence[int] = (0, 1, 2)) -> tuple[list[StudyCell], list[str]]:
    """The sealed cells of the sweep (``[]`` arguments: :data:`FAULT_CELLS`'s) and the default rows left out because
    they have no ``configs/row/`` file yet (a row named in ``methods`` must have one: :func:`study.grid.grid`)."""
    if benchmark not in FAULT_CELLS:
        raise ValueError(f"benchmark must be one of {sorted(FAULT_CELLS)}; got {benchmark!r}")
    if any(int(s) < 0 for s in seeds) or not seeds:
        raise ValueError(f"seeds must be a non-empty list of seeds >= 0; got {list(seeds)}")
    d = FAULT_CELLS[benchmark]
    absent = [] if methods else [m for m in d["methods"] if m not in rows()]
    methods = list(methods) or [m for m in d["methods"] if m not in absent]
    cells = grid(list(tasks) or list(d["tasks"]), list(regimes) or list(d["regimes"]), methods, seeds, benchmark=benchmark,
                 layouts="sealed")
    return cells, absent


def sweep(cells: Sequence[StudyCell], faults: Sequence[str] = SWEEP_FAULTS, levels: Sequence[int] | None = None) -> list[FaultRun]:
    """Every cell's runs, cell by cell: the clean run first (level 0 asked for), then each fault's levels in order.
    ``levels`` None: 0 and every level of each fault; a level a named fault lacks is a ValueError."""
    bad = [f for f in faults if f not in SWEEP_FAULTS]
    if bad or not faults:
        raise ValueError(f"faults must be a non-empty subset of {list(SWEEP_FAULTS)}; got {list(faults)}")
    if levels is not None:
        for f in faults:
            wrong = [k for k in levels if not 0 <= int(k) <= fault_levels(f)]
            if wrong:
                raise ValueError(f"levels must be in 0..{fault_levels(f)} for fault {f} (configs/fault/{f}.yaml's "
                                 f"{fault_levels(f)} severities; 0 = clean); got {wrong}")
    want = {f: range(1, fault_levels(f) + 1) if levels is None else sorted({int(k) for k in levels if int(k) > 0}) for f in faults}
    clean = levels is None or 0 in levels
    return [r for c in cells for r in ([FaultRun(c, CLEAN, 0)] if clean else []) + [FaultRun(c, f, k) for f in faults for k in want[f]]]


def run_faults(runs: Sequence[FaultRun], runs_dir: str | Path = "outputs/study", results_dir: str | Path = "results",
               episodes_per_region: int = 10, jobs: int = 1, extra: Sequence[str] = (), dry_run: bool = False) -> dict[str, list]:
    """Evaluate the runs whose file is missing. Returns ``{"done", "skipped", "missing", "failed", "todo"}``: runs, except
    ``missing``: the cells whose checkpoint does not exist (their runs are neither launched nor failed)."""
    if not 1 <= episodes_per_region <= SEALED_EPISODES:
        raise ValueError(f"episodes_per_region must be in 1..{SEALED_EPISODES} (the sealed layouts of a cell); got {episodes_per_region}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1; got {jobs}")
    skipped = [r for r in runs if r.results_file(results_dir).exists()]
    pending = [r for r in runs if r not in skipped]
    absent = {r.cell: r.checkpoint(runs_dir) for r in pending if not r.checkpoint(runs_dir).is_file()}
    for c, ck in absent.items():
        print(f"no checkpoint: {c.task} {c.label} {c.method} seed{c.seed} ({portable_path(ck)}): skipped")
    missing = list(absent)
    todo = [r for r in pending if r.cell not in missing]
    if dry_run:
        for r in todo:
            print(f"{shlex.join(r.command(runs_dir, episodes_per_region, extra))}  # -> {r.results_file(results_dir)}")
        return {"done": [], "skipped": skipped, "missing": missing, "failed": [], "todo": todo}

    def one(r: FaultRun) -> bool:
        out = r.eval_dir(runs_dir) / "results.json"
        out.unlink(missing_ok=True)  # a stale one from an earlier run never stands in for this one
        r.eval_dir(runs_dir).mkdir(parents=True, exist_ok=True)
        with open(r.cell.run_dir(runs_dir) / "faults.log", "a") as f:
            rc = subprocess.run(r.command(runs_dir, episodes_per_region, extra), stdout=f, stderr=subprocess.STDOUT).returncode
        try:
            if rc != 0 or not out.is_file():
                raise ValueError(f"eval.py exited with {rc}")
            atomic_write_text(json.dumps(r.record(json.loads(out.read_text()), runs_dir, episodes_per_region), indent=1),
                              r.results_file(results_dir))
        except ValueError as e:
            log.info("FAILED %s %s (%s; log: %s)", r.cell, r.name, e, r.cell.run_dir(runs_dir) / "faults.log")
            return False
        log.info("done %s %s", r.cell, r.name)
        return True

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        oks = list(pool.map(one, todo))
    return {"done": [r for r, ok in zip(todo, oks) if ok], "skipped": skipped, "missing": missing,
            "failed": [r for r, ok in zip(todo, oks) if not ok], "todo": todo}


OPTIONS = {"benchmark": "tabletop", "tasks": "", "regimes": "", "methods": "", "seeds": "0,1,2", "faults": ",".join(SWEEP_FAULTS),
           "levels": "", "runs_dir": "outputs/study", "results_dir": "results", "episodes_per_region": "10", "jobs": "1",
           "dry_run": "false"}


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(name)s] %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] and args[0] in HELP:
        print(__doc__)
        return 0

    def body() -> int:
        own, extra = args, []
        if "--" in args:
            i = args.index("--")
            own, extra = args[:i], args[i + 1:]
        kv = parse_kv(own, OPTIONS)
        cells, absent = fault_cells(kv["benchmark"], *(to_list(k, kv[k]) for k in ("tasks", "regimes", "methods")),
                                    to_list("seeds", kv["seeds"], int))
        if absent:
            print(f"left out (no configs/row/ file yet): {', '.join(absent)}")
        levels = to_list("levels", kv["levels"], int) or None
        runs = sweep(cells, to_list("faults", kv["faults"]), levels)
        out = run_faults(runs, kv["runs_dir"], kv["results_dir"], to_int("episodes_per_region", kv["episodes_per_region"], 1),
                         to_int("jobs", kv["jobs"], 1), extra, to_bool("dry_run", kv["dry_run"]))
        print(f"{len(out['done'])} fault evaluation(s) done, {len(out['skipped'])} skipped (files exist), "
              f"{len(out['missing'])} cell(s) without a checkpoint, {len(out['failed'])} failed")
        for r in out["failed"]:
            print(f"  failed: {r.cell} {r.name} (log: {r.cell.run_dir(kv['runs_dir']) / 'faults.log'})")
        return 1 if out["failed"] else 0

    return run(body)


if __name__ == "__main__":
    sys.exit(main())
