"""The viewpoint study as one command: train and evaluate every cell of the grid, skip finished ones.

    python -m study run [benchmark=tabletop|metaworld] [tasks=<the benchmark's study tasks>] [regimes=fixed,diverse]
        [methods=<the rows with default: true>] [seeds=0] [jobs=1] [experiment=cpu] [demos=25,50,100]
        [runs_dir=outputs/study] [results_dir=results] [layouts=shared|sealed] [dry_run=true] [-- <more train.py overrides>]
    python -m study run curves [same grid arguments] [regions=fixed] [steps=1500,2000]
                                                       # learning curves: every kept checkpoint evaluated
    python -m study report                             # docs/results.md + chart (+ learning curves) from the cell files

A cell is (task, regime, method, seed) on a benchmark (the task names it); the methods are the study rows, ``configs/row/<method>.yaml``
(:mod:`study.rows`: dp_none, dp_argus, dp_kyc_absolute_ray_scaled (KYC), dp_vista_depth by default; also dp_kyc, dp_kyc_absolute,
dp_argus_features, dp_argus_learned_camera, dp_argus_vggt, dp_argus_vggt_calib, dda_none, dda_argus). Each runs
``train.py experiment=<experiment> row=<method>`` (rows of another head: ``experiment=<experiment>_<head>``,
e.g. ``cpu_dda``; on Meta-World ``<experiment>_metaworld``, e.g. ``cpu_metaworld``) in
``<runs_dir>/[metaworld/]<task>/<regime>/<method>/seed<S>``; after its last step the run evaluates itself
(``final_eval``: the training cameras and the five regions x 10 layouts, the reported seeds) and writes
``<results_dir>/[metaworld/]<task>/<regime>/<method>/seed<S>.json`` (:func:`study.paths.cell_path`),
the file the tables are made from; commit it.

- ``benchmark=metaworld``: the Meta-World grid (tasks default to :data:`study.paths.STUDY_TASKS` ``["metaworld"]``,
  the five tasks of the study); every task runs the one recipe, ``experiment=cpu`` -> ``cpu_metaworld``.

- ``layouts=sealed``: the protocol's cells (:mod:`study.protocol`): the final evaluation scores the sealed layout
  family, 30 layouts per region (training cameras and (a)-(e)), and the cell lives apart, in
  ``<results_dir>/sealed/[metaworld/]<task>/<regime>/<method>/seed<S>.json`` (runs in ``<runs_dir>/sealed/...``): an
  exploratory cell's file neither stands in for it nor is written over. Extra overrides (after ``--``) make the cell
  exploratory in the report (its recorded recipe is no longer the protocol's).
- A cell whose results file exists is skipped; a killed cell resumes exactly from its last
  checkpoint (``resume=true``) the next time the study runs.
- The datasets of the grid are generated first, one at a time, so parallel cells (``jobs=2`` on
  two cores: one torch thread each) never race to write the same dataset.
- ``experiment=cpu`` keeps a weights-only checkpoint every 500 steps (``keep_freq``); ``curves``
  evaluates each in the five regions (fixed regime: and its training cameras) into
  ``<...>/<method>/curve/seed<S>_step<N>.json`` (success vs dataset passes, the paper's efficiency plot).
- ``demos=25,50,100``: the same cells on datasets of N demonstrations (generated once each), filed
  under ``<task>/<regime>-<N>demos/``; the report plots success vs demonstrations.
- The DP rows of the grid as one Hydra multirun (no skipping): ``python train.py -m experiment=cpu
  row=dp_none,dp_argus,dp_kyc_absolute_ray_scaled,dp_vista_depth dataset.regime=fixed,diverse seed=0,1,2 final_eval.results_file=results/${dataset.task}/${dataset.regime}/${method}/seed${seed}.json``.
"""

from __future__ import annotations

import functools
import json
import logging
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from argus.cli import HELP, parse_kv, run, to_bool, to_int, to_list
from argus_bench import BENCHMARK_TASKS, benchmark_of
from argus_bench.evaluate import SEALED_EPISODES
from runner.datasets import ensure_dataset
from study.paths import STUDY_TASKS, benchmark_dir, config_dir, eval_script, train_script
from study.protocol import family_cell_path, family_dir
from study.rows import StudyRow, default_methods, rows

log = logging.getLogger("argus.study")


@dataclass(frozen=True)
class StudyCell:
    """One cell of the grid: a study row (``method``) trained on (task, regime[, demos]) with one seed."""

    task: str
    regime: str
    method: str
    seed: int
    demos: int | None = None  # None: the experiment's dataset; N: a dataset of N demonstrations (efficiency)
    layouts: str = "shared"  # the final evaluation's layout family; sealed: the protocol's, filed under <results>/sealed/

    @property
    def label(self) -> str:
        """The regime's name in results/: ``fixed``, or ``fixed-50demos`` for a demonstration-count cell."""
        return self.regime if self.demos is None else f"{self.regime}-{self.demos}demos"

    def results_file(self, results_dir: str | Path) -> Path:
        return family_cell_path(results_dir, self.task, self.label, self.method, self.seed, self.layouts)

    def run_dir(self, runs_dir: str | Path) -> Path:
        return (Path(runs_dir) / family_dir(self.layouts) / benchmark_dir(self.task) / self.task / self.label / self.method
                / f"seed{self.seed}")

    def eval_overrides(self) -> list[str]:
        """The final evaluation's plan beyond train.yaml's: the sealed family's layouts, 30 per region (the
        training cameras and (a)-(e), as every cell)."""
        if self.layouts == "shared":
            return []
        return [f"final_eval.layouts={self.layouts}", f"final_eval.episodes_per_region={SEALED_EPISODES}"]

    @property
    def benchmark(self) -> str:
        return benchmark_of(self.task)

    @property
    def row(self) -> StudyRow:
        """The study row (``configs/row/<method>.yaml``) this cell trains."""
        return rows()[self.method]

    def experiment(self, base: str = "cpu") -> str:
        """The recipe this cell trains with: ``base`` for DP heads, else ``<base>_<head>`` (``cpu_dda``), with
        ``_<benchmark>`` after ``base`` off the tabletop (``cpu_metaworld``)."""
        return self.row.experiment(base if self.benchmark == "tabletop" else f"{base}_{self.benchmark}")

    def dataset_overrides(self, experiment: str = "cpu") -> list[str]:
        """A demonstration-count cell's dataset: the experiment's own root with ``_<N>demos`` appended."""
        if self.demos is None:
            return []
        return [f"dataset.generate.episodes={self.demos}", "dataset.generate_missing=true",
                f"dataset.root={experiment_dataset_root(self.experiment(experiment), self.task, self.regime)}_{self.demos}demos"]

    def command(self, experiment: str, runs_dir: str | Path, results_dir: str | Path, extra: Sequence[str] = ()) -> list[str]:
        run = self.run_dir(runs_dir)
        resume = ["resume=true"] if (run / "checkpoints" / "last.pt").exists() else []
        return [sys.executable, str(train_script()), f"experiment={self.experiment(experiment)}", f"row={self.method}",
                f"dataset.task={self.task}", f"dataset.regime={self.regime}", *self.dataset_overrides(experiment), f"seed={self.seed}",
                f"method={self.method}", "final_eval.enabled=true", *self.eval_overrides(),
                f"final_eval.results_file={self.results_file(results_dir)}",
                f"final_eval.lock={Path(runs_dir) / 'final_eval.lock'}",  # cells side by side evaluate in turn (memory)
                f"hydra.run.dir={run}", "progress=false", *resume, *extra]


@functools.lru_cache(maxsize=None)
def experiment_dataset_root(experiment: str, task: str, regime: str) -> str:
    """``dataset.root`` as the experiment resolves it for (task, regime) (unresolved ``paths.*`` kept relative)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"experiment={experiment}", f"dataset.task={task}", f"dataset.regime={regime}"])
    return str(cfg.dataset.root)


def grid(tasks: Sequence[str], regimes: Sequence[str], methods: Sequence[str], seeds: Sequence[int],
         demos: Sequence[int | None] = (None,), benchmark: str = "tabletop", layouts: str = "shared") -> list[StudyCell]:
    """The cells, seed-major (all methods of seed 0 first: a partial study is a complete table);
    ``demos``: dataset sizes (None = the experiment's own), for the success-vs-demonstrations curve;
    ``tasks`` must be ``benchmark``'s; ``layouts``: the final evaluations' layout family (:func:`study.protocol.family_dir`)."""
    family_dir(layouts)  # ValueError for an unknown family
    if benchmark not in BENCHMARK_TASKS:
        raise ValueError(f"benchmark must be one of {sorted(BENCHMARK_TASKS)}; got {benchmark!r}")
    bad = [d for d in demos if d is not None and int(d) < 1]
    if bad:
        raise ValueError(f"demos must be positive demonstration counts; got {bad}")
    unknown = [m for m in methods if m not in rows()]
    if unknown:
        raise ValueError(f"methods must be among the study rows (configs/row/) {sorted(rows())}; got {unknown}")
    from argus_bench.tabletop.cameras import REGIMES

    for name, vals, ok in (("tasks", tasks, BENCHMARK_TASKS[benchmark]), ("regimes", regimes, REGIMES)):
        bad = [v for v in vals if v not in ok]
        if bad:
            raise ValueError(f"{name} must be among {sorted(ok)}" + (f" (benchmark={benchmark})" if name == "tasks" else "")
                             + f"; got {bad}")
    return [StudyCell(t, r, m, int(s), None if d is None else int(d), layouts)
            for s in seeds for d in demos for t in tasks for r in regimes for m in methods]


def prepare_datasets(cells: Sequence[StudyCell], experiment: str, extra: Sequence[str] = ()) -> None:
    """Generate each (task, regime) dataset of the grid that does not exist yet (as train.py would)."""
    from hydra import compose, initialize_config_dir

    seen, composed = set(), set()
    for c in cells:
        key = (c.experiment(experiment), c.task, c.regime, c.demos)  # the rows of one (task, regime) share it (no row sets dataset.*)
        if key in composed:
            continue
        composed.add(key)
        own = c.dataset_overrides(experiment)  # composes a config itself: outside the block below
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose("train", overrides=[f"experiment={c.experiment(experiment)}", f"row={c.method}", f"dataset.task={c.task}",
                                              f"dataset.regime={c.regime}", *own,
                                              *[o for o in extra if o.startswith(("dataset", "paths."))]])
        if str(cfg.dataset.root) in seen:  # recipes may share a dataset (cpu and cpu_dda do)
            continue
        seen.add(str(cfg.dataset.root))
        ensure_dataset(cfg.dataset)


def run_study(cells: Sequence[StudyCell], experiment: str = "cpu", runs_dir: str | Path = "outputs/study",
              results_dir: str | Path = "results", jobs: int = 1, extra: Sequence[str] = (), dry_run: bool = False) -> dict:
    """Train + evaluate the cells whose results are missing; returns ``{"done", "skipped", "failed"}`` lists."""
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1; got {jobs}")
    todo = [c for c in cells if not c.results_file(results_dir).exists()]
    skipped = [c for c in cells if c not in todo]
    for c in skipped:
        log.info("skip %s (results exist: %s)", c, c.results_file(results_dir))
    if dry_run:
        for c in todo:
            print(shlex.join(c.command(experiment, runs_dir, results_dir, extra)))
        return {"done": [], "skipped": skipped, "failed": [], "todo": todo}
    missing = sorted({e for c in todo if not (config_dir() / "experiment" / f"{(e := c.experiment(experiment))}.yaml").is_file()})
    if missing:
        raise ValueError(f"experiment={experiment} needs configs/experiment/<name>.yaml for every cell; missing {missing}")
    if todo:
        prepare_datasets(todo, experiment, extra)

    def one(c: StudyCell) -> bool:
        if c.results_file(results_dir).exists():  # written meanwhile (another machine, a pulled commit)
            log.info("skip %s (results appeared: %s)", c, c.results_file(results_dir))
            return True
        run = c.run_dir(runs_dir)
        run.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        log.info("start %s in %s", c, run)
        with open(run / "study.log", "a") as f:
            rc = subprocess.run(c.command(experiment, runs_dir, results_dir, extra), stdout=f, stderr=subprocess.STDOUT).returncode
        ok = rc == 0 and c.results_file(results_dir).exists()
        log.info("%s %s after %.1f min (log: %s)", "done" if ok else f"FAILED (exit {rc})", c, (time.perf_counter() - t0) / 60,
                 run / "study.log")
        return ok

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        oks = list(pool.map(one, todo))
    return {"done": [c for c, ok in zip(todo, oks) if ok], "skipped": skipped,
            "failed": [c for c, ok in zip(todo, oks) if not ok], "todo": todo}


CURVE_REGIONS = ("a", "b", "c", "d", "e")


def curve_file(results_dir: str | Path, cell: StudyCell, step: int) -> Path:
    """``<results_dir>/<task>/<regime>/<method>/curve/seed<S>_step<N>.json``: one point of a learning curve."""
    return cell.results_file(results_dir).parent / "curve" / f"seed{cell.seed}_step{int(step):07d}.json"


def run_curves(cells: Sequence[StudyCell], runs_dir: str | Path = "outputs/study", results_dir: str | Path = "results",
               episodes_per_region: int = 10, jobs: int = 1, dry_run: bool = False,
               regions: Sequence[str] | None = None, steps: Sequence[int] | None = None) -> dict:
    """Evaluate every kept checkpoint (``checkpoints/step_<N>.pt``, ``keep_freq``) of the cells' runs in the five
    regions (reported seeds; fixed regime: and its training cameras): the learning curves (success vs dataset
    passes). ``regions`` narrows what is scored (e.g. ``["fixed"]``: the training cameras only, a cheap curve) and
    ``steps`` which checkpoints. A point whose file already holds the regions asked for is skipped; one that holds
    fewer is scored again in both its own and the asked regions, so no point loses a region."""
    known = ("fixed", *CURVE_REGIONS)  # the training cameras, then the five regions: the order points are scored in
    if regions is not None and (not regions or any(r not in known for r in regions)):
        raise ValueError(f"regions must be among {list(known)}; got {list(regions)}")
    todo = []
    for c in cells:
        fixed = c.regime.split("-")[0] == "fixed"
        # fixed regime: also its own cameras, where plain DP does learn (passes to 80% there: the paper's 4-6x)
        want = list(regions) if regions is not None else (["fixed"] if fixed else []) + list(CURVE_REGIONS)
        for ck in sorted((c.run_dir(runs_dir) / "checkpoints").glob("step_*.pt")):
            step = int(ck.stem.split("_")[1])
            if steps is not None and step not in steps:
                continue
            dest = curve_file(results_dir, c, step)
            have = list(json.loads(dest.read_text()).get("successes", {})) if dest.exists() else []
            if not set(want) <= set(have):
                todo.append((c, step, ck, sorted(set(want) | set(have), key=known.index)))

    def one(item: tuple[StudyCell, int, Path, list[str]]) -> bool:
        c, step, ck, scored = item
        dest = curve_file(results_dir, c, step)
        cmd = [sys.executable, str(eval_script()), f"checkpoint={ck}", f"env.regions=[{','.join(scored)}]",
               f"env.episodes_per_region={episodes_per_region}", "env.seed=0", f"env.layouts={c.layouts}", f"method={c.method}",
               f"results_file={dest}",
               "env.videos_per_region=0", "progress=false", f"hydra.run.dir={c.run_dir(runs_dir) / 'eval_curve' / ck.stem}"]
        if dry_run:
            print(shlex.join(cmd))
            return True
        with open(c.run_dir(runs_dir) / "curves.log", "a") as f:
            rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode
        log.info("%s %s step %d", "done" if rc == 0 and dest.exists() else f"FAILED (exit {rc})", c, step)
        return rc == 0 and dest.exists()

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        oks = list(pool.map(one, todo))
    return {"done": [t[:3] for t, ok in zip(todo, oks) if ok], "failed": [t[:3] for t, ok in zip(todo, oks) if not ok]}


def _parse(argv: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    own = {"benchmark": "tabletop", "tasks": "", "regimes": "fixed,diverse", "methods": ",".join(default_methods()), "seeds": "0", "demos": "", "jobs": "1",
           "experiment": "cpu", "runs_dir": "outputs/study", "results_dir": "results", "dry_run": "false", "layouts": "shared",
           "regions": "", "steps": ""}
    argv = list(argv)
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    return parse_kv(argv, own), extra


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(name)s] %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] and args[0] in HELP:
        print(__doc__)
        return 0
    curves = bool(args) and args[0] == "curves"

    def body() -> int:
        own, extra = _parse(args[1:] if curves else args)
        seeds, jobs = to_list("seeds", own["seeds"], int), to_int("jobs", own["jobs"], 1)
        if any(s < 0 for s in seeds):
            raise ValueError(f"seeds must be >= 0; got {own['seeds']!r}")
        demos: list[int | None] = [*to_list("demos", own["demos"], int)] or [None]
        dry = to_bool("dry_run", own["dry_run"])
        bench = own["benchmark"]
        if bench not in STUDY_TASKS:
            raise ValueError(f"benchmark must be one of {sorted(STUDY_TASKS)}; got {bench!r}")
        tasks = to_list("tasks", own["tasks"]) or list(STUDY_TASKS[bench])
        cells = grid(tasks, *(to_list(k, own[k]) for k in ("regimes", "methods")), seeds, demos, benchmark=bench,
                     layouts=own["layouts"])
        regions, steps = to_list("regions", own["regions"]) or None, to_list("steps", own["steps"], int) or None
        if not curves and (regions or steps):
            raise ValueError(f"regions= and steps= belong to 'study run curves'; got regions={own['regions']!r} "
                             f"steps={own['steps']!r} for the study itself")
        if curves:
            cur = run_curves(cells, own["runs_dir"], own["results_dir"], jobs=jobs, dry_run=dry, regions=regions, steps=steps)
            print(f"{len(cur['done'])} learning-curve point(s) evaluated, {len(cur['failed'])} failed")
            return 1 if cur["failed"] else 0
        out = run_study(cells, own["experiment"], own["runs_dir"], own["results_dir"], jobs, extra, dry)
        print(f"{len(out['done'])} cell(s) done, {len(out['skipped'])} skipped (results exist), {len(out['failed'])} failed")
        for c in out["failed"]:
            print(f"  failed: {c} (log: {c.run_dir(own['runs_dir']) / 'study.log'})")
        return 1 if out["failed"] else 0

    return run(body)


if __name__ == "__main__":
    sys.exit(main())
