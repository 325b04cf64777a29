"""The protocol's tuning search as data: its settings, their training overrides, their result files and the decision.

``configs/study/protocol.yaml``'s ``search`` block (:func:`load_search`) is a coordinate search in three stages,
``image_size -> crop -> steps``, each starting from the previous stage's winner, run for every search row on the
search cells (fixed regime) with two seeds, scored on the validation layouts (``env.seed=1``, 10 per region, the
training cameras and (a)-(e)). A :class:`Setting` is one point of it, named ``s64_crop0.9_steps3500``
(``sframed64_...`` for the raw-view framing option); its cells live in::

    results/search/<setting>/[metaworld/]<task>/fixed/<method>/seed<S>.json     (study.paths.cell_path)

Nothing is chosen anywhere but here (:func:`decide`): the metric is the success over every episode of a setting
(both cells, both seeds, six regions: 240), and a difference under 2 points is a tie that goes to the cheaper
setting (fewer steps, then the smaller image), else to the stage's incumbent (the setting carried into it).
This module launches nothing (:mod:`study.search` does, through :mod:`study.grid`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

from argus_bench.evaluate import EvalResult
from study.paths import cell_path, config_dir
from study.protocol import plan_issues, protocol_file
from study.rows import rows

__all__ = ["RECORDED_PX", "ROBUST_CONDITIONS", "RobustOption", "SearchCell", "SearchPlan", "Setting", "SettingScore",
           "StageResult", "cell_files", "decide", "fault_file", "framing_available", "load_search", "read_setting",
           "reads_raw_views", "robust_dir", "robust_files", "robust_options", "robust_scores", "stage_settings", "winners"]

RECORDED_PX = 64
"""The size the experiments record their demonstrations at (``dataset.generate.image_size``; roots ``..._cpu64``)."""

TIE_POINTS = Fraction(2)
"""Protocol v1's tie band (percentage points): the decision text must say it (:func:`load_search` checks)."""

ROBUST_CONDITIONS: tuple[tuple[str, int], ...] = (("none", 0), ("extrinsic", 2), ("extrinsic", 3), ("depth", 1), ("dropout", 2))
"""``robust_augmentation.metric`` of protocol v1: clean, extrinsic levels 2 and 3, depth level 1, dropout level 2."""

# The protocol's words this module implements; another wording is another protocol, refused rather than guessed.
_DECISION = ("the highest metric; a difference under 2 percentage points is a tie, and a tie goes to the cheaper "
             "setting (fewer steps, then the smaller image), else to the stage's incumbent (crop on)")
_ROBUST_DECISION = "the highest metric; a difference under 2 percentage points is a tie, and a tie goes to the first option"
_ROBUST_METRIC = ("mean validation success over clean, extrinsic levels 2 and 3, depth level 1 and dropout level 2 "
                  "(configs/fault/), on the validation layouts")
_STAGES = ("image_size", "crop", "steps")
_TIE_REASONS = ("fewer steps", "the smaller image", "the incumbent", "the first option")


@dataclass(frozen=True)
class SearchCell:
    """One search cell: (benchmark, task, regime)."""

    benchmark: str
    task: str
    regime: str


@dataclass(frozen=True, order=True)
class Setting:
    """One point of the search: each view's ``size`` (px, or ``"framed64"``), the random ``crop`` ratio, ``steps``."""

    size: int | str
    crop: float
    steps: int

    @property
    def framed(self) -> bool:
        """The raw-view framing option: raw views recorded at 128 px, cropped to the canonical box, resized."""
        return isinstance(self.size, str)

    @property
    def px(self) -> int:
        """The image size the network reads (``framed64``: 64)."""
        return int(str(self.size).removeprefix("framed"))

    @property
    def name(self) -> str:
        return f"s{self.size}_crop{float(self.crop)}_steps{int(self.steps)}"

    def cost_key(self, incumbent: Setting) -> tuple:
        """The tie-break order: fewer steps, then the smaller image the network reads, else the incumbent
        (``framed64`` and ``64`` are one size: the incumbent, 64, takes their tie)."""
        return (self.steps, self.px, self != incumbent)


@dataclass(frozen=True)
class SearchPlan:
    """``protocol.yaml``'s ``search`` block, typed."""

    rows: tuple[str, ...]
    cells: tuple[SearchCell, ...]
    seeds: tuple[int, ...]
    eval_seed: int
    episodes_per_region: int
    regions: tuple[str, ...]
    start: Setting                                  # stage 1's own defaults (its first option, crop, steps)
    options: Mapping[str, tuple]                    # stage -> options (image_size: sizes; crop: ratios; steps)
    raw_view_options: tuple[str, ...]               # image_size options of the raw-camera rows only
    robust_row: str
    robust_cells: tuple[SearchCell, ...]
    robust_seeds: tuple[int, ...]
    robust_options: tuple[Mapping[str, Any], ...]   # {extrinsic: [cm, deg], depth: k}

    @property
    def stages(self) -> tuple[str, ...]:
        return _STAGES

    def expected_files(self) -> int:
        return len(self.cells) * len(self.seeds)


def _size(v: Any, where: str) -> int | str:
    if isinstance(v, int) and not isinstance(v, bool) and v > 0:
        return v
    if isinstance(v, str) and v.startswith("framed") and v.removeprefix("framed").isdigit():
        return v
    raise ValueError(f"{where} must hold image sizes (px) or framed<px>; got {v!r}")


def _text(s: Any) -> str:
    return " ".join(str(s).split())


def load_search(path: str | Path | None = None) -> SearchPlan:
    """The search of the protocol at ``path`` (default :func:`study.protocol.protocol_file`). ValueError naming the
    key when one is missing, or when the decision or robust metric is not protocol v1's (this code implements
    those words, not others)."""
    from omegaconf import OmegaConf

    p = Path(path) if path is not None else protocol_file()
    if not p.is_file():
        raise ValueError(f"path must be the protocol file (configs/study/protocol.yaml); got {str(p)!r}, which does not exist")
    c = OmegaConf.to_container(OmegaConf.load(p), resolve=True)
    s, val = c.get("search"), (c.get("layouts") or {}).get("validation")
    if not isinstance(s, Mapping) or not isinstance(val, Mapping):
        raise ValueError(f"{p}: the protocol must give search and layouts.validation; got keys {sorted(c)}")
    try:
        stages = {st["name"]: st for st in s["stages"]}
        if tuple(stages) != _STAGES:
            raise ValueError(f"{p}: search.stages must be {list(_STAGES)} in that order; got {list(stages)}")
        if _text(s["decision"]) != _DECISION:
            raise ValueError(f"{p}: search.decision is not protocol v1's rule (study/search_plan.py implements "
                             f"{_DECISION!r}); got {_text(s['decision'])!r}")
        rob = s["robust_augmentation"]
        if _text(rob["decision"]) != _ROBUST_DECISION or _text(rob["metric"]) != _ROBUST_METRIC:
            raise ValueError(f"{p}: search.robust_augmentation's metric or decision is not protocol v1's; got "
                             f"{_text(rob['metric'])!r} / {_text(rob['decision'])!r}")
        first = stages["image_size"]
        sizes = tuple(_size(v, "search.stages.image_size.options") for v in first["options"])
        framed = tuple(_size(v, "search.stages.image_size.raw_view_options") for v in first.get("raw_view_options") or ())
        cells = tuple(SearchCell(str(x["benchmark"]), str(x["task"]), str(x["regime"])) for x in s["cells"])
        rcells = tuple(SearchCell(str(x["benchmark"]), str(x["task"]), str(x["regime"])) for x in rob["cells"])
        if val["family"] != "shared":
            raise ValueError(f"{p}: layouts.validation.family must be shared (env.seed picks it); got {val['family']!r}")
        return SearchPlan(
            tuple(s["rows"]), cells, tuple(int(x) for x in s["seeds"]), int(val["seed"]), int(val["episodes_per_region"]),
            tuple(val["regions"]), Setting(sizes[0], float(first["crop_ratio"]), int(first["steps"])),
            {"image_size": sizes, "crop": tuple(float(x) for x in stages["crop"]["options"]),
             "steps": tuple(int(x) for x in stages["steps"]["options"])},
            tuple(str(x) for x in framed), "dp_argus_robust", rcells, tuple(int(x) for x in rob["seeds"]),
            tuple(dict(o) for o in rob["options"]))
    except (KeyError, TypeError) as e:
        raise ValueError(f"{p}: the search block lacks or mistypes {e}") from None


@functools.lru_cache(maxsize=None)
def row_preprocess(method: str) -> str:
    """The preprocessing group a study row selects (``none``, ``argus``, ``rgbd``, ...)."""
    from omegaconf import OmegaConf

    row = rows().get(method)
    if row is None:
        raise ValueError(f"rows must be study rows (configs/row/) {sorted(rows())}; got {method!r}")
    for d in OmegaConf.to_container(OmegaConf.load(row.path)).get("defaults") or ():
        if isinstance(d, Mapping) and "override /preprocess" in d:
            return str(d["override /preprocess"])
    return "none"  # train.yaml's default preprocessing


def reads_raw_views(method: str) -> bool:
    """Whether the row's head reads the raw cameras (every preprocessing but ARGUS's canonical view)."""
    return row_preprocess(method) != "argus"


def framing_available() -> bool:
    """Whether the raw-view framing option (``preprocess=<none|rgbd>_framed``) exists: ``framed64`` needs it."""
    return (config_dir() / "preprocess" / "none_framed.yaml").is_file()


def stage_settings(plan: SearchPlan, stage: str, method: str, incumbent: Setting) -> list[Setting]:
    """The settings of ``stage`` for ``method``, starting from ``incumbent`` (stage 1: ``plan.start``)."""
    if stage == "image_size":
        sizes = [*plan.options["image_size"], *(plan.raw_view_options if reads_raw_views(method) else ())]
        return [replace(incumbent, size=s) for s in sizes]
    if stage == "crop":
        return [replace(incumbent, crop=c) for c in plan.options["crop"]]
    if stage == "steps":
        return [replace(incumbent, steps=n) for n in plan.options["steps"]]
    raise ValueError(f"stage must be one of {list(_STAGES)}; got {stage!r}")


def cell_files(plan: SearchPlan, results_dir: str | Path, setting_dir: str, method: str,
               cells: Sequence[SearchCell] | None = None, seeds: Sequence[int] | None = None) -> list[tuple[SearchCell, int, Path]]:
    """(cell, seed, results file) of one setting's cells, seed-major."""
    return [(c, s, cell_path(Path(results_dir) / setting_dir, c.task, c.regime, method, s))
            for s in (plan.seeds if seeds is None else seeds) for c in (plan.cells if cells is None else cells)]


@dataclass
class SettingScore:
    """A setting's validation files read back: successes and episodes in all, per benchmark, and their cost."""

    setting: Any  # a Setting (a robust option: RobustOption)
    files: int = 0
    expected: int = 0
    successes: int = 0
    episodes: int = 0
    per_benchmark: dict[str, list[int]] | None = None  # benchmark -> [successes, episodes]
    train_seconds: float = 0.0
    prep_seconds: float = 0.0
    problems: tuple[str, ...] = ()

    @property
    def complete(self) -> bool:
        return self.files == self.expected and not self.problems

    @property
    def metric(self) -> Fraction | None:
        """Success over every episode, in percent (exact); None without episodes."""
        return Fraction(100 * self.successes, self.episodes) if self.episodes else None


def check_validation(res: EvalResult, plan: SearchPlan, steps: int | None) -> list[str]:
    """Why a file is not one of the search's validation cells (``[]``: it is)."""
    out = []
    if res.layouts != "shared" or res.timing.get("eval_seed") != plan.eval_seed:
        out.append(f"layouts {res.layouts} seed {res.timing.get('eval_seed')}, not the validation layouts (shared, seed {plan.eval_seed})")
    out += plan_issues(res, plan.episodes_per_region, plan.regions)
    if steps is not None and res.timing.get("step") not in (None, steps):
        out.append(f"trained {res.timing.get('step')} steps, not {steps}")
    return out


def prep_seconds(timing: Mapping[str, Any]) -> float:
    """Data preparation recorded in a cell's timing: every ``*_seconds`` but ``train_seconds`` (none so far)."""
    return float(sum(v for k, v in timing.items() if k.endswith("_seconds") and k != "train_seconds" and isinstance(v, (int, float))))


def score_files(plan: SearchPlan, setting: Any, files: Sequence[tuple[SearchCell, int, Path]],
                steps: int | None = None, fault: tuple[str, int] = ("none", 0)) -> SettingScore:
    """Read one setting's (or robust condition's) files: counts over ``plan.regions``, problems, training cost."""
    sc = SettingScore(setting, expected=len(files), per_benchmark={})
    problems = []
    for cell, seed, path in files:
        if not path.is_file():
            continue
        res = EvalResult.load(path)
        why = check_validation(res, plan, steps)
        met = (str(res.fault.get("name", "none")), int(res.fault.get("level") or 0))
        if met != fault and not (fault[1] == 0 and met[1] == 0):
            why.append(f"fault {met[0]} level {met[1]}, not {fault[0]} level {fault[1]}")
        if why:
            problems.append(f"{path}: {'; '.join(why)}")
            continue
        sc.files += 1
        n, e = sum(int(res.successes[r]) for r in plan.regions), len(plan.regions) * int(res.episodes_per_region)
        sc.successes, sc.episodes = sc.successes + n, sc.episodes + e
        b = sc.per_benchmark.setdefault(cell.benchmark, [0, 0])
        b[0], b[1] = b[0] + n, b[1] + e
        sc.train_seconds += float(res.timing.get("train_seconds") or 0.0)
        sc.prep_seconds += prep_seconds(res.timing)
    sc.problems = tuple(problems)
    return sc


def read_setting(plan: SearchPlan, results_dir: str | Path, method: str, setting: Setting) -> SettingScore:
    return score_files(plan, setting, cell_files(plan, results_dir, setting.name, method), setting.steps)


@dataclass
class StageResult:
    """One stage of one row: its incumbent, its settings' scores and (complete only) its winner and why."""

    stage: str
    method: str
    incumbent: Setting
    scores: list[SettingScore]
    winner: Setting | None = None
    why: str = ""

    @property
    def complete(self) -> bool:
        return all(s.complete for s in self.scores)


def decide(scores: Sequence[SettingScore], incumbent: Setting | None) -> tuple[Any, str]:
    """The protocol's rule: the highest metric; a setting under :data:`TIE_POINTS` below it ties, and a tie goes to
    the cheaper setting (fewer steps, then the smaller image), else the incumbent; ``incumbent`` None (the robust
    augmentation's rule): a tie goes to the first option. (None, "incomplete ...") until every setting has all its
    files."""
    if not scores:
        raise ValueError("scores must hold the stage's settings; got none")
    if not all(s.complete for s in scores):
        have, want = sum(s.files for s in scores), sum(s.expected for s in scores)
        bad = sum(len(s.problems) for s in scores)
        return None, f"incomplete ({have}/{want} files" + (f", {bad} not validation cells" if bad else "") + ")"
    best = max(s.metric for s in scores)
    tied = [s for s in scores if best - s.metric < TIE_POINTS]
    order = {id(s): (*(s.setting.cost_key(incumbent) if incumbent is not None else (0, 0, 0)), i)  # last: the
             for i, s in enumerate(scores)}                                                         # protocol's order
    win = min(tied, key=lambda s: order[id(s)])
    if len(tied) == 1:
        return win.setting, "the highest metric"
    base = f"tie within {TIE_POINTS} points among {', '.join(s.setting.name for s in tied)}"
    k, nxt = order[id(win)], min(order[id(s)] for s in tied if s is not win)
    reason = _TIE_REASONS[next(i for i in range(len(k)) if k[i] != nxt[i])]
    return win.setting, f"{base}: {reason}"


def stage_result(plan: SearchPlan, results_dir: str | Path, method: str, stage: str, incumbent: Setting) -> StageResult:
    scores = [read_setting(plan, results_dir, method, s) for s in stage_settings(plan, stage, method, incumbent)]
    win, why = decide(scores, incumbent)
    return StageResult(stage, method, incumbent, scores, win, why)


def winners(plan: SearchPlan, results_dir: str | Path, method: str) -> list[StageResult]:
    """The row's stages read from the files, in order, as far as they go: each complete stage's winner is the
    next stage's incumbent; the list ends at the first incomplete stage (included)."""
    out, inc = [], plan.start
    for stage in plan.stages:
        r = stage_result(plan, results_dir, method, stage, inc)
        out.append(r)
        if r.winner is None:
            break
        inc = r.winner
    return out


@dataclass(frozen=True)
class RobustOption:
    """One ``robust_augmentation`` option on top of dp_argus's chosen ``setting``: training extrinsic error
    ``extrinsic`` (cm, deg) and the depth model at ``depth`` x the published noise curve."""

    setting: Setting
    extrinsic: tuple[float, float]
    depth: float

    @property
    def name(self) -> str:
        return f"{self.setting.name}_ext{self.extrinsic[0]}-{self.extrinsic[1]}_depth{self.depth:g}"


def robust_options(plan: SearchPlan, setting: Setting) -> list[RobustOption]:
    out = []
    for i, o in enumerate(plan.robust_options):
        e = o.get("extrinsic")
        if not isinstance(e, Sequence) or len(e) != 2 or not isinstance(o.get("depth"), (int, float)):
            raise ValueError(f"search.robust_augmentation.options[{i}] must be {{extrinsic: [cm, deg], depth: k}}; got {o!r}")
        out.append(RobustOption(setting, (float(e[0]), float(e[1])), float(o["depth"])))
    return out


def robust_dir(option: RobustOption) -> str:
    """The option's folder under the search's results: ``robust/<setting>_ext1.0-1.0_depth1``."""
    return f"robust/{option.name}"


def fault_file(clean: Path, fault: tuple[str, int]) -> Path:
    """A robust cell's faulted evaluation beside its clean one: ``<...>/<method>/faults/seed<S>_<fault><k>.json``."""
    return clean.parent / "faults" / f"{clean.stem}_{fault[0]}{fault[1]}.json"


def robust_files(plan: SearchPlan, results_dir: str | Path, option: RobustOption,
                 fault: tuple[str, int]) -> list[tuple[SearchCell, int, Path]]:
    files = cell_files(plan, results_dir, robust_dir(option), plan.robust_row, plan.robust_cells, plan.robust_seeds)
    return files if fault[1] == 0 else [(c, s, fault_file(p, fault)) for c, s, p in files]


def robust_scores(plan: SearchPlan, results_dir: str | Path, option: RobustOption) -> tuple[SettingScore, list[SettingScore]]:
    """(pooled over :data:`ROBUST_CONDITIONS`, per condition): the conditions weigh alike (same episodes each), so
    the pooled success is their mean."""
    per = [score_files(plan, option, robust_files(plan, results_dir, option, f), option.setting.steps, f)
           for f in ROBUST_CONDITIONS]
    pooled = SettingScore(option, sum(s.files for s in per), sum(s.expected for s in per), sum(s.successes for s in per),
                          sum(s.episodes for s in per), {}, per[0].train_seconds, per[0].prep_seconds,
                          tuple(p for s in per for p in s.problems))
    return pooled, per
