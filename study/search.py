"""The protocol's tuning search (``configs/study/protocol.yaml``, ``search``) as one command, reproducible from files.

    python -m study search [stage=image_size|crop|steps|robust] [rows=dp_argus,dp_none,dp_rgbd] [jobs=1]
        [dry_run=true] [runs_dir=outputs/search] [results_dir=results/search] [-- <more train.py overrides>]
    python -m study search report [results_dir=results/search]      # (or: decide) the tables, the winners,
                                                                    #   results/search/summary.md, the recipes to freeze

A stage's settings come from the protocol (:mod:`study.search_plan`): stage 1 (``image_size``) from its own defaults
(crop 0.9, 3500 steps; the raw-camera rows also ``framed64``), each later stage from the previous stage's winner as
the committed result files decide it; without ``stage=`` each row runs its first stage not yet complete. Every
(row, setting, cell, seed) whose file is missing trains as a grid cell (:func:`study.grid.run_study`, experiment
``cpu`` / ``cpu_metaworld``) with the setting's overrides, into::

    results/search/<setting>/[metaworld/]<task>/fixed/<method>/seed<S>.json       (runs: outputs/search/<setting>/...)

    final_eval.seed=1 policy.crop_ratio=<c> dataset.canonical.crop_ratio=<c> dataset.canonical.image_size=[<S>,<S>]
    steps=<N>  [+ for S != 64: dataset.generate.image_size=<S> dataset.default_root=<the experiment's root, _cpu<S>>]

``stage=robust``: ``dp_argus_robust`` on dp_argus's chosen setting with each ``robust_augmentation`` option, into
``results/search/robust/<setting>_ext<cm>-<deg>_depth<k>/...``; each cell is then scored under the metric's faults
(``eval.py fault=<f> fault.severity=<k>``, validation layouts) into ``<...>/dp_argus_robust/faults/seed<S>_<f><k>.json``.

``report`` reads every file back: per row and stage, each setting's episodes and success (the metric: every
episode of both cells, both seeds, six regions), and once a stage is complete, its winner by the protocol's rule;
then each row's training cost (``train_seconds`` and any recorded data preparation). It writes
``<results_dir>/summary.md`` (generated: never edit it) and, once all three stages are complete for every search row,
prints what ``configs/study/recipes.yaml`` and its recipe files should hold, without writing them.
"""

from __future__ import annotations

import logging
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from argus.cli import HELP, parse_kv, run, to_bool, to_int, to_list
from study.grid import StudyCell, experiment_dataset_root, run_study
from study.paths import config_dir, eval_script
from study.rows import rows
from study.search_plan import (RECORDED_PX, ROBUST_CONDITIONS, RobustOption, SearchPlan, Setting, StageResult, decide, row_preprocess,
                               fault_file, framing_available, load_search, robust_dir, robust_options, robust_scores,
                               stage_settings, winners)

__all__ = ["augment_overrides", "fault_eval_command", "main", "recipes_text", "report", "run_search", "setting_overrides",
           "stage_plan"]

log = logging.getLogger("argus.study.search")

STAGES = ("image_size", "crop", "steps", "robust")
FRAMING_MISSING = "framed64 needs the raw-view framing option (preprocess.frame)"
FRAMED_FROM_PX = 128
"""framed<S>: the raw views are recorded at this size (the protocol's stage 1), then framed to S px."""


def setting_overrides(plan: SearchPlan, setting: Setting, cell: StudyCell, experiment: str = "cpu") -> list[str]:
    """The train.py overrides of ``setting`` for ``cell``: the validation layouts and the setting's size, crop and
    steps; at a size other than :data:`~study.search_plan.RECORDED_PX`, demonstrations recorded at that size, in the
    experiment's own root with ``_cpu64`` -> ``_cpu<S>``; ``framed<S>``: the row's ``<preprocess>_framed`` preset on
    demonstrations recorded at :data:`FRAMED_FROM_PX`."""
    if setting.framed and not framing_available():
        raise ValueError(FRAMING_MISSING)
    s, c = setting.px, float(setting.crop)
    out = [f"final_eval.seed={plan.eval_seed}", *_eval_plan(plan), f"policy.crop_ratio={c}", f"dataset.canonical.crop_ratio={c}",
           f"dataset.canonical.image_size=[{s},{s}]", f"steps={int(setting.steps)}"]
    recorded = FRAMED_FROM_PX if setting.framed else s
    if setting.framed:  # the raw views recorded at 128 px, each cropped to the canonical box and resized to s px
        out.append(f"preprocess={row_preprocess(cell.method)}_framed")
    if recorded != RECORDED_PX:
        root = experiment_dataset_root(cell.experiment(experiment), cell.task, cell.regime)
        tail = f"_cpu{RECORDED_PX}"
        if not root.endswith(tail):
            raise ValueError(f"dataset.default_root of experiment={cell.experiment(experiment)} must end with {tail} "
                             f"(the {RECORDED_PX} px recording); got {root!r}")
        out += [f"dataset.generate.image_size={recorded}", f"dataset.default_root={root.removesuffix(tail)}_cpu{recorded}"]
    return out


def _eval_plan(plan: SearchPlan) -> list[str]:
    """final_eval's regions / layouts per region, where the protocol's validation plan differs from train.yaml's."""
    from omegaconf import OmegaConf

    fe = OmegaConf.load(config_dir() / "train.yaml").final_eval
    out = [] if list(fe.regions) == list(plan.regions) else [f"final_eval.regions=[{','.join(plan.regions)}]"]
    return out + ([] if int(fe.episodes_per_region) == plan.episodes_per_region
                  else [f"final_eval.episodes_per_region={plan.episodes_per_region}"])


def _depth_level(k: float) -> dict:
    """configs/fault/depth.yaml's level whose noise is ``k`` x the published curve."""
    from omegaconf import OmegaConf

    levels = OmegaConf.to_container(OmegaConf.load(config_dir() / "fault" / "depth.yaml").severities)
    hit = [lv for lv in levels if float(lv["noise"]) == float(k)]
    if not hit:
        raise ValueError(f"robust_augmentation depth must be a noise multiple of configs/fault/depth.yaml "
                         f"{[lv['noise'] for lv in levels]}; got {k}")
    return hit[0]


def augment_overrides(option: RobustOption) -> list[str]:
    """dp_argus_robust's augmentation for ``option``: one extrinsic level (cm, deg) and the depth model's level
    (configs/fault/depth.yaml's entry of that noise multiple); the row's probabilities stay."""
    d = _depth_level(option.depth)
    return [f"preprocess.augment.extrinsic=[{{translation_cm:{option.extrinsic[0]},rotation_deg:{option.extrinsic[1]}}}]",
            f"preprocess.augment.depth=[{{noise:{d['noise']},holes:{d['holes']}}}]"]


def fault_eval_command(plan: SearchPlan, cell: StudyCell, run_dir: Path, dest: Path, fault: tuple[str, int]) -> list[str]:
    """eval.py on the cell's last checkpoint under ``fault`` (name, level), on the validation layouts."""
    name, k = fault
    return [sys.executable, str(eval_script()), f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}", f"fault={name}",
            f"fault.severity={k}", f"env.seed={plan.eval_seed}", f"env.regions=[{','.join(plan.regions)}]",
            f"env.episodes_per_region={plan.episodes_per_region}", "env.layouts=shared", f"method={cell.method}",
            f"results_file={dest}", "env.videos_per_region=0", "progress=false",
            f"hydra.run.dir={run_dir / 'eval_fault' / f'{name}{k}'}"]


def _incumbent(plan: SearchPlan, results_dir: str | Path, method: str, stage: str) -> tuple[Setting, list[StageResult]]:
    ws = winners(plan, results_dir, method)
    i = plan.stages.index(stage)
    if i == 0:
        return plan.start, ws
    if len(ws) < i or ws[i - 1].winner is None:
        last = ws[-1]
        raise ValueError(f"stage={stage} for {method} starts from stage {plan.stages[i - 1]}'s winner, but stage "
                         f"{last.stage} is {last.why} under {results_dir}: finish it first (or pick rows=)")
    return ws[i - 1].winner, ws


def stage_plan(plan: SearchPlan, stage: str | None, methods: Sequence[str], results_dir: str | Path,
               experiment: str = "cpu") -> tuple[list[tuple[str, list[StudyCell], list[str]]], list[str]]:
    """What a stage trains: ``([(setting folder, cells, overrides), ...], notes)``, seed-major (every row and setting
    of seed 0 first). ``stage`` None: each row's first incomplete stage."""
    if stage is not None and stage not in STAGES:
        raise ValueError(f"stage must be one of {', '.join(STAGES)}; got {stage!r}")
    groups: dict[tuple, tuple[str, list[StudyCell], list[str]]] = {}
    notes: list[str] = []
    if stage == "robust":
        ws = winners(plan, results_dir, "dp_argus")
        if len(ws) < len(plan.stages) or ws[-1].winner is None:
            raise ValueError(f"stage=robust starts from dp_argus's chosen recipe; dp_argus's stage {ws[-1].stage} is {ws[-1].why}")
        for opt in robust_options(plan, ws[-1].winner):
            for seed in plan.robust_seeds:
                for sc in plan.robust_cells:
                    c = StudyCell(sc.task, sc.regime, plan.robust_row, seed)
                    ov = [*setting_overrides(plan, opt.setting, c, experiment), *augment_overrides(opt)]
                    groups.setdefault((seed, opt.name, sc.benchmark), (robust_dir(opt), [], ov))[1].append(c)
        return sorted_groups(groups), notes
    for method in methods:
        if method not in plan.rows:
            raise ValueError(f"rows must be among the search rows {list(plan.rows)}; got {method!r}")
        st = stage
        if st is None:
            ws = winners(plan, results_dir, method)
            if ws[-1].winner is not None and len(ws) == len(plan.stages):
                notes.append(f"{method}: every stage is complete (winner {ws[-1].winner.name})")
                continue
            st = ws[-1].stage
        inc, _ = _incumbent(plan, results_dir, method, st)
        for setting in stage_settings(plan, st, method, inc):
            for seed in plan.seeds:
                for sc in plan.cells:
                    c = StudyCell(sc.task, sc.regime, method, seed)
                    try:
                        ov = setting_overrides(plan, setting, c, experiment)
                    except ValueError as e:
                        note = f"skip {setting.name} ({method}): {e}"
                        notes += [note] if note not in notes else []
                        continue
                    groups.setdefault((seed, setting.name, sc.benchmark), (setting.name, [], ov))[1].append(c)
    return sorted_groups(groups), notes


def sorted_groups(groups: dict) -> list[tuple[str, list[StudyCell], list[str]]]:
    """Seed-major; within a seed the order the groups were planned in (protocol order)."""
    keys = sorted(groups, key=lambda k: (k[0], list(groups).index(k)))
    return [groups[k] for k in keys]


def run_search(plan: SearchPlan, stage: str | None, methods: Sequence[str], jobs: int = 1, dry_run: bool = False,
               runs_dir: str | Path = "outputs/search", results_dir: str | Path = "results/search",
               extra: Sequence[str] = (), experiment: str = "cpu") -> dict:
    """Train + evaluate the stage's missing cells (:func:`study.grid.run_study`); ``stage=robust`` also scores each
    cell under the metric's faults. Returns ``{"done", "skipped", "failed", "todo", "notes"}``."""
    groups, notes = stage_plan(plan, stage, methods, results_dir, experiment)
    for n in notes:
        if dry_run:
            print(f"# {n}")
        else:
            log.warning("%s", n)
    out: dict[str, list] = {"done": [], "skipped": [], "failed": [], "todo": [], "notes": notes}
    for folder, cells, ov in groups:
        r = run_study(cells, experiment, Path(runs_dir) / folder, Path(results_dir) / folder, jobs, [*ov, *extra], dry_run)
        for k in ("done", "skipped", "failed", "todo"):
            out[k] += r[k]
        if stage == "robust":
            for c in cells:
                if c in r["failed"]:
                    continue
                for f in ROBUST_CONDITIONS[1:]:
                    dest = fault_file(c.results_file(Path(results_dir) / folder), f)
                    if dest.exists():
                        continue
                    cmd = fault_eval_command(plan, c, c.run_dir(Path(runs_dir) / folder), dest, f)
                    if dry_run:
                        print(shlex.join(cmd))
                        continue
                    with open(c.run_dir(Path(runs_dir) / folder) / "faults.log", "a") as fh:
                        rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT).returncode
                    if rc != 0 or not dest.exists():
                        out["failed"].append((c, f))
    return out


# ----------------------------------------------------------------------------------------------------- the report

def _pct(n: int, e: int) -> str:
    return f"{100 * n / e:.1f}% ({n}/{e})" if e else "-"


def _stage_table(r: StageResult, plan: SearchPlan) -> list[str]:
    benches = [b for b in dict.fromkeys(c.benchmark for c in plan.cells)]
    lines = [f"| setting | files | episodes | success | {' | '.join(benches)} | train min / cell | |",
             "|" + "---|" * (6 + len(benches))]
    for s in r.scores:
        pb = s.per_benchmark or {}
        mark = "**winner**" if r.winner == s.setting else ("incumbent" if s.setting == r.incumbent else "")
        per = " | ".join(_pct(*pb[b]) if b in pb else "-" for b in benches)
        cost = f"{s.train_seconds / s.files / 60:.1f}" if s.files else "-"
        lines.append(f"| {s.setting.name} | {s.files}/{s.expected} | {s.episodes} | {_pct(s.successes, s.episodes)} | "
                     f"{per} | {cost} | {mark} |")
    lines.append("")
    lines.append(f"winner: {r.winner.name} ({r.why})" if r.winner else f"no winner: {r.why}")
    lines += [f"- not counted: {p}" for s in r.scores for p in s.problems]
    return lines


def _robust_section(plan: SearchPlan, results_dir: str | Path, setting: Setting) -> tuple[list[str], RobustOption | None]:
    conds = [f"{n} {k}" if k else "clean" for n, k in ROBUST_CONDITIONS]
    lines = [f"## {plan.robust_row} (robust_augmentation, on dp_argus's {setting.name})", "",
             f"| option | files | episodes | metric | {' | '.join(conds)} | |", "|" + "---|" * (5 + len(conds))]
    scored = [(opt, *robust_scores(plan, results_dir, opt)) for opt in robust_options(plan, setting)]
    win, why = decide([p for _, p, _ in scored], None)
    for opt, p, per in scored:
        lines.append(f"| {opt.name} | {p.files}/{p.expected} | {p.episodes} | {_pct(p.successes, p.episodes)} | "
                     + " | ".join(_pct(s.successes, s.episodes) for s in per) + f" | {'**winner**' if opt == win else ''} |")
    pooled = [p for _, p, _ in scored]
    lines += ["", f"winner: {win.name} ({why})" if win else f"no winner: {why}"]
    lines += [f"- not counted: {q}" for p in pooled for q in p.problems]
    return lines, win


def report(plan: SearchPlan, results_dir: str | Path = "results/search") -> tuple[str, dict[str, Setting], RobustOption | None]:
    """(summary markdown, {row: chosen setting} for the rows whose three stages are complete, the robust winner)."""
    lines = ["# The tuning search (protocol v1)", "",
             f"Generated by `python -m study search report` from the files under `{results_dir}/`; do not edit it.",
             f"Metric: success over every validation episode of a setting ({len(plan.cells)} cells x {len(plan.seeds)} seeds "
             f"x {len(plan.regions)} regions x {plan.episodes_per_region} layouts = "
             f"{len(plan.cells) * len(plan.seeds) * len(plan.regions) * plan.episodes_per_region} episodes, env.seed={plan.eval_seed}). "
             "A difference under 2 points is a tie: fewer steps, then the smaller image, else the incumbent.", ""]
    chosen: dict[str, Setting] = {}
    for method in plan.rows:
        ws = winners(plan, results_dir, method)
        lines += [f"## {method}", ""]
        for i, stage in enumerate(plan.stages):
            if i < len(ws):
                r = ws[i]
                lines += [f"### stage {i + 1}: {stage} (from {r.incumbent.name})", "", *_stage_table(r, plan), ""]
            else:
                lines += [f"### stage {i + 1}: {stage}", "", f"waits for stage {plan.stages[i - 1]}", ""]
        scores = [s for r in ws for s in r.scores]
        seen = {s.setting: s for s in scores}.values()  # a setting carried into the next stage counts once
        n = sum(s.files for s in seen)
        train, prep = sum(s.train_seconds for s in seen), sum(s.prep_seconds for s in seen)
        lines += [f"training cost: {n} cells, {train / 3600:.2f} h training"
                  + (f" ({train / n / 60:.1f} min per cell)" if n else "")
                  + (f", {prep / 3600:.2f} h data preparation" if prep else ", data preparation not recorded in the cell files"), ""]
        if len(ws) == len(plan.stages) and ws[-1].winner is not None:
            chosen[method] = ws[-1].winner
            lines += [f"chosen: {ws[-1].winner.name}", ""]
    robust = None
    if "dp_argus" in chosen:
        sec, robust = _robust_section(plan, results_dir, chosen["dp_argus"])
        lines += [*sec, ""]
    return "\n".join(lines).rstrip() + "\n", chosen, robust


def _recipe_file(plan: SearchPlan, base: str, setting: Setting, method: str, bench: str) -> str:
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(OmegaConf.load(config_dir() / "experiment" / f"{base}.yaml"), resolve=False)
    root = str(raw["dataset"]["default_root"])  # the interpolation as written (${paths.data_dir}/..._cpu64)
    s, c = setting.px, float(setting.crop)
    body = ["# @package _global_", f"# Protocol v1: {method}'s recipe on {bench}, chosen by the tuning search "
            f"(results/search/summary.md): {setting.name}.", "defaults:", f"  - {base}", "", f"steps: {setting.steps}",
            "policy:", f"  crop_ratio: {c}", "dataset:", "  canonical:", f"    crop_ratio: {c}", f"    image_size: [{s}, {s}]"]
    if s != RECORDED_PX:
        body += ["  generate:", f"    image_size: {s}", f"  default_root: {root.removesuffix(f'_cpu{RECORDED_PX}')}_cpu{s}"]
    return "\n".join(body) + "\n"


def recipes_text(plan: SearchPlan, chosen: dict[str, Setting], robust: RobustOption | None) -> str:
    """What configs/study/recipes.yaml and its recipe files (configs/experiment/protocol_v1_*.yaml) should hold."""
    from omegaconf import OmegaConf

    proto = OmegaConf.to_container(OmegaConf.load(plan_path()), resolve=True)
    other = proto["search"].get("other_rows") or {}
    out_map: dict[str, dict[str, str]] = {}
    files: dict[str, str] = {}
    for bench, b in proto["benchmarks"].items():
        base = "cpu" if bench == "tabletop" else f"cpu_{bench}"
        names = [*b.get("rows", ()), *[m for v in b.values() if isinstance(v, dict) for m in v.get("rows", ())]]
        m = out_map.setdefault(bench, {})
        for row in dict.fromkeys(names):
            suffix = "" if bench == "tabletop" else f"_{bench}"
            if row in chosen:
                m[row] = f"protocol_v1_{row}{suffix}"
                files[m[row]] = _recipe_file(plan, base, chosen[row], row, bench)
            elif row == plan.robust_row and "dp_argus" in chosen:
                m[row] = f"protocol_v1_dp_argus{suffix}"  # dp_argus's recipe; the augmentation lives in the row file
            elif row == "dp3" and "dp_none" in chosen:
                m[row] = f"protocol_v1_dp3{suffix}"
                files[m[row]] = (f"# @package _global_\n# Protocol v1: dp3 on {bench}: plain DP's chosen steps, crop-free "
                                 f"point input.\ndefaults:\n  - {base}\n\nsteps: {chosen['dp_none'].steps}\n")
            elif str(other.get(row, "")).strip() == "current":
                m[row] = rows()[row].experiment(base)
            else:
                m[row] = f"<not chosen: {row}>"
    text = ["# configs/study/recipes.yaml", OmegaConf.to_yaml({"experiments": out_map}).rstrip()]
    for name, body in files.items():
        text += ["", f"# configs/experiment/{name}.yaml", body.rstrip()]
    if robust is not None:
        text += ["", f"# configs/row/{plan.robust_row}.yaml: preprocess.augment <- {' '.join(augment_overrides(robust))}"]
    else:
        text += ["", f"# configs/row/{plan.robust_row}.yaml: the augmentation waits for stage=robust"]
    return "\n".join(text) + "\n"


def plan_path() -> Path:
    from study.protocol import protocol_file

    return protocol_file()


# ----------------------------------------------------------------------------------------------------- the CLI

def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(name)s] %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] and args[0] in HELP:
        print(__doc__)
        return 0
    deciding = bool(args) and args[0] in ("report", "decide")

    def body() -> int:
        plan = load_search()
        if deciding:
            own = parse_kv(args[1:], {"results_dir": "results/search"})
            text, chosen, robust = report(plan, own["results_dir"])
            dest = Path(own["results_dir"]) / "summary.md"
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(text)
            print(text + f"\n(written: {dest})")
            if set(chosen) == set(plan.rows):
                print("\nAll three stages are complete for every search row. The recipes to freeze (not written):\n")
                print(recipes_text(plan, chosen, robust))
            return 0
        a, extra = list(args), []
        if "--" in a:
            i = a.index("--")
            a, extra = a[:i], a[i + 1:]
        own = parse_kv(a, {"stage": "", "rows": ",".join(plan.rows), "jobs": "1", "dry_run": "false",
                           "runs_dir": "outputs/search", "results_dir": "results/search"})
        out = run_search(plan, own["stage"] or None, to_list("rows", own["rows"]), to_int("jobs", own["jobs"], 1),
                         to_bool("dry_run", own["dry_run"]), own["runs_dir"], own["results_dir"], extra)
        print(f"{len(out['done'])} cell(s) done, {len(out['skipped'])} skipped (results exist), {len(out['failed'])} failed"
              + (f", {len(out['notes'])} note(s)" if out["notes"] else ""))
        return 1 if out["failed"] else 0

    return run(body)


if __name__ == "__main__":
    sys.exit(main())
