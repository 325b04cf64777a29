"""The viewpoint study as one command: train and evaluate every cell of the grid, skip finished ones.

    python -m study.grid [tasks=pick_place] [regimes=fixed,diverse] \
        [methods=dp_none,dp_argus,dp_kyc,dp_vista_depth] [seeds=0]   (also: dp_kyc_absolute, dp_argus_features, dp_argus_learned_camera,
        dp_argus_vggt, dda_none, dda_argus) [jobs=1] [experiment=cpu] \
        [demos=25,50,100] [runs_dir=outputs/study] [results_dir=results] [dry_run=true] [-- <more train.py overrides>]
    python -m study.grid curves [same grid arguments]   # learning curves: every kept checkpoint evaluated
    python -m study.report study      # docs/results.md + chart (+ learning curves) from the cell files

A cell is (task, regime, method, seed). Each runs ``train.py experiment=<experiment>`` (DDA methods:
``experiment=<experiment>_dda``, e.g. ``cpu_dda``) with the method's overrides in
``<runs_dir>/<task>/<regime>/<method>/seed<S>``; after its last step the run
evaluates itself (``final_eval``: the training cameras and the five regions x 10 layouts, the
reported seeds) and writes ``<results_dir>/<task>/<regime>/<method>/seed<S>.json``
(:func:`study.report.cell_path`), the file the tables are made from; commit it.

- A cell whose results file exists is skipped; a killed cell resumes exactly from its last
  checkpoint (``resume=true``) the next time the study runs.
- The datasets of the grid are generated first, one at a time, so parallel cells (``jobs=2`` on
  two cores: one torch thread each) never race to write the same dataset.
- ``experiment=cpu`` keeps a weights-only checkpoint every 500 steps (``keep_freq``); ``curves``
  evaluates each in the five regions into ``<...>/<method>/curve/seed<S>_step<N>.json`` (success vs
  dataset passes, the paper's efficiency plot).
- ``demos=25,50,100``: the same cells on datasets of N demonstrations (generated once each), filed
  under ``<task>/<regime>-<N>demos/``; the report plots success vs demonstrations.
- The same grid as one Hydra multirun (no skipping): ``python train.py -m experiment=cpu
  preprocess=none,argus,kyc,vista_depth dataset.regime=fixed,diverse seed=0,1,2 final_eval.publish=true``.
"""

from __future__ import annotations

import functools
import logging
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from study.report import cell_path
from argus.cli import parse_kv, run

log = logging.getLogger("argus.study")

METHODS: dict[str, tuple[str, ...]] = {
    "dp_none": ("policy=dp", "preprocess=none"),
    "dp_argus": ("policy=dp", "preprocess=argus"),
    "dp_kyc": ("policy=dp", "preprocess=kyc"),  # relative actions, as the KYC paper
    "dp_kyc_absolute": ("policy=dp", "preprocess=kyc", "policy.action_mode=absolute"),  # diagnosis: KYC's rays, DP's actions
    "dp_vista_depth": ("policy=dp", "preprocess=vista_depth"),
    # end to end through the layer (render online at every step: several times the cost of dp_argus on a CPU)
    "dp_argus_features": ("policy=dp", "preprocess=argus", "preprocess.features=8"),
    "dp_argus_learned_camera": ("policy=dp", "preprocess=argus", "canonical.learnable=true"),
    # RGB only: the benchmark's own VGGT (make vggt-bench) instead of sensor depth, in training and evaluation
    "dp_argus_vggt": ("policy=dp", "preprocess=argus", "reconstruction=vggt", "reconstruction.weights=checkpoints/vggt_bench",
                      "reconstruction.image_width=null"),
    # 3D Diffuser Actor on the scene from sensor depth (classical 3DDA) or on ARGUS's aligned cloud
    "dda_none": ("policy=dda", "preprocess=none"),
    "dda_argus": ("policy=dda", "preprocess=argus"),
}
"""Study methods -> train.py overrides (the method name is also the results directory and the table row).
A method whose head is not DP trains with that head's recipe, ``experiment=<experiment>_<policy>`` (``cpu_dda``)."""

DEFAULT_METHODS = ("dp_none", "dp_argus", "dp_kyc", "dp_vista_depth")

TRAIN_SCRIPT = Path(__file__).resolve().parents[1] / "train.py"


@dataclass(frozen=True)
class StudyCell:
    task: str
    regime: str
    method: str
    seed: int
    demos: int | None = None  # None: the experiment's dataset; N: a dataset of N demonstrations (efficiency)

    @property
    def label(self) -> str:
        """The regime's name in results/: ``fixed``, or ``fixed-50demos`` for a demonstration-count cell."""
        return self.regime if self.demos is None else f"{self.regime}-{self.demos}demos"

    def results_file(self, results_dir: str | Path) -> Path:
        return cell_path(results_dir, self.task, self.label, self.method, self.seed)

    def run_dir(self, runs_dir: str | Path) -> Path:
        return Path(runs_dir) / self.task / self.label / self.method / f"seed{self.seed}"

    def experiment(self, base: str = "cpu") -> str:
        """The recipe this cell trains with: ``base`` for DP heads, else ``<base>_<policy>`` (``cpu_dda``)."""
        policy = next(o.split("=", 1)[1] for o in METHODS[self.method] if o.startswith("policy="))
        return base if policy == "dp" else f"{base}_{policy}"

    def dataset_overrides(self, experiment: str = "cpu") -> list[str]:
        """A demonstration-count cell's dataset: the experiment's own root with ``_<N>demos`` appended."""
        if self.demos is None:
            return []
        return [f"dataset.generate.episodes={self.demos}",
                f"dataset.root={experiment_dataset_root(self.experiment(experiment), self.task, self.regime)}_{self.demos}demos"]

    def command(self, experiment: str, runs_dir: str | Path, results_dir: str | Path, extra: Sequence[str] = ()) -> list[str]:
        run = self.run_dir(runs_dir)
        resume = ["resume=true"] if (run / "checkpoints" / "last.pt").exists() else []
        return [sys.executable, str(TRAIN_SCRIPT), f"experiment={self.experiment(experiment)}", *METHODS[self.method],
                f"dataset.task={self.task}", f"dataset.regime={self.regime}", *self.dataset_overrides(experiment), f"seed={self.seed}",
                f"method={self.method}", "final_eval.enabled=true", f"final_eval.results_file={self.results_file(results_dir)}",
                f"hydra.run.dir={run}", "progress=false", *resume, *extra]


@functools.lru_cache(maxsize=None)
def experiment_dataset_root(experiment: str, task: str, regime: str) -> str:
    """``dataset.root`` as the experiment resolves it for (task, regime) (unresolved ``paths.*`` kept relative)."""
    from hydra import compose, initialize_config_dir

    from policies.cache import config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"experiment={experiment}", f"dataset.task={task}", f"dataset.regime={regime}"])
    return str(cfg.dataset.root)


def grid(tasks: Sequence[str], regimes: Sequence[str], methods: Sequence[str], seeds: Sequence[int],
         demos: Sequence[int | None] = (None,)) -> list[StudyCell]:
    """The cells, seed-major (all methods of seed 0 first: a partial study is a complete table);
    ``demos``: dataset sizes (None = the experiment's own), for the success-vs-demonstrations curve."""
    bad = [d for d in demos if d is not None and int(d) < 1]
    if bad:
        raise ValueError(f"demos must be positive demonstration counts; got {bad}")
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"methods must be among {sorted(METHODS)}; got {unknown}")
    from argus_bench.tabletop.cameras import REGIMES
    from argus_bench.tabletop.tasks import TASKS

    for name, vals, ok in (("tasks", tasks, TASKS), ("regimes", regimes, REGIMES)):
        bad = [v for v in vals if v not in ok]
        if bad:
            raise ValueError(f"{name} must be among {sorted(ok)}; got {bad}")
    return [StudyCell(t, r, m, int(s), None if d is None else int(d))
            for s in seeds for d in demos for t in tasks for r in regimes for m in methods]


def prepare_datasets(cells: Sequence[StudyCell], experiment: str, extra: Sequence[str] = ()) -> None:
    """Generate each (task, regime) dataset of the grid that does not exist yet (as train.py would)."""
    from hydra import compose, initialize_config_dir

    from policies.build import open_dataset_meta
    from policies.cache import config_dir

    seen = set()
    for c in cells:
        own = c.dataset_overrides(experiment)  # composes a config itself: outside the block below
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose("train", overrides=[f"experiment={c.experiment(experiment)}", f"dataset.task={c.task}",
                                              f"dataset.regime={c.regime}", *own,
                                              *[o for o in extra if o.startswith(("dataset", "paths."))]])
        if str(cfg.dataset.root) in seen:  # recipes may share a dataset (cpu and cpu_dda do)
            continue
        seen.add(str(cfg.dataset.root))
        open_dataset_meta(cfg.dataset)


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
               episodes_per_region: int = 10, jobs: int = 1, dry_run: bool = False) -> dict:
    """Evaluate every kept checkpoint (``checkpoints/step_<N>.pt``, ``keep_freq``) of the cells' runs in the five
    regions (reported seeds): the learning curves (success vs dataset passes). Existing points are skipped."""
    todo = []
    for c in cells:
        for ck in sorted((c.run_dir(runs_dir) / "checkpoints").glob("step_*.pt")):
            step = int(ck.stem.split("_")[1])
            if not curve_file(results_dir, c, step).exists():
                todo.append((c, step, ck))
    eval_script = TRAIN_SCRIPT.with_name("eval.py")

    def one(item: tuple[StudyCell, int, Path]) -> bool:
        c, step, ck = item
        dest = curve_file(results_dir, c, step)
        cmd = [sys.executable, str(eval_script), f"checkpoint={ck}", f"env.regions=[{','.join(CURVE_REGIONS)}]",
               f"env.episodes_per_region={episodes_per_region}", "env.seed=0", f"method={c.method}", f"results_file={dest}",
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
    return {"done": [t for t, ok in zip(todo, oks) if ok], "failed": [t for t, ok in zip(todo, oks) if not ok]}


def _parse(argv: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    own = {"tasks": "pick_place", "regimes": "fixed,diverse", "methods": ",".join(DEFAULT_METHODS), "seeds": "0", "demos": "", "jobs": "1",
           "experiment": "cpu", "runs_dir": "outputs/study", "results_dir": "results", "dry_run": "false"}
    argv = list(argv)
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    return parse_kv(argv, own), extra


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(name)s] %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in args):
        print(__doc__)
        return 0
    curves = bool(args) and args[0] == "curves"

    def body() -> int:
        own, extra = _parse(args[1:] if curves else args)
        split = lambda s: [x for x in s.replace(" ", "").strip("[]").split(",") if x]  # noqa: E731
        try:
            seeds, jobs = [int(s) for s in split(own["seeds"])], int(own["jobs"])
        except ValueError:
            raise ValueError(f"seeds and jobs must be integers; got seeds={own['seeds']!r} jobs={own['jobs']!r}") from None
        try:
            demos = [int(d) for d in split(own["demos"])] or [None]
        except ValueError:
            raise ValueError(f"demos must be integers (e.g. demos=25,50,100); got {own['demos']!r}") from None
        cells = grid(split(own["tasks"]), split(own["regimes"]), split(own["methods"]), seeds, demos)
        dry = own["dry_run"].lower() in ("1", "true", "yes")
        if curves:
            cur = run_curves(cells, own["runs_dir"], own["results_dir"], jobs=jobs, dry_run=dry)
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
