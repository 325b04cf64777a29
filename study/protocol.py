"""The study's protocol: where its cells live and which cells are protocol cells.

A protocol cell is scored on the sealed layouts (:data:`argus_bench.evaluate.LAYOUTS`: each region its own 30
layouts, which no earlier result used) and filed apart from the exploratory cells, so that neither is skipped or
overwritten for the other::

    results/[metaworld/]<task>/<regime>/<method>/seed<S>.json           the shared family (every result so far)
    results/sealed/[metaworld/]<task>/<regime>/<method>/seed<S>.json    the sealed family (python -m study run layouts=sealed)
    outputs/study/sealed/...                                             its training runs

Only cells that meet the protocol file (``configs/study/protocol.yaml``, :func:`load_protocol`) make the report's
headline tables (:func:`protocol_issues`): the sealed layouts and their plan (regions, layouts per region), the
protocol's recipe for the cell's benchmark and head with no override beyond the cell's own
(:func:`runner.provenance.recipe_record`), and training code that was one clean commit (``commit``, ``dirty``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from argus_bench.evaluate import EVAL_CAMERAS, LAYOUTS
from study.paths import cell_path, config_dir
from study.rows import rows

__all__ = ["Protocol", "expected_experiment", "family_cell_path", "family_dir", "load_protocol", "plan_issues", "protocol_file", "protocol_issues",
           "split_protocol"]

_SHA = re.compile(r"^[0-9a-f]{40}$")


def family_dir(layouts: str) -> Path:
    """The folder of a layout family's cells under ``results/`` and ``outputs/study/``: ``.`` for the shared
    family (the results so far stay where they are), the family's name otherwise (``sealed``)."""
    if layouts not in LAYOUTS:
        raise ValueError(f"layouts must be one of {list(LAYOUTS)}; got {layouts!r}")
    return Path(".") if layouts == "shared" else Path(layouts)


def family_cell_path(results_dir: str | Path, task: str, regime: str, method: str, seed: int, layouts: str = "shared") -> Path:
    """:func:`study.paths.cell_path` inside the family's folder (:func:`family_dir`):
    ``results/sealed/metaworld/pick-place-v3/fixed/dp_argus/seed0.json``."""
    return cell_path(Path(results_dir) / family_dir(layouts), task, regime, method, seed)


@dataclass(frozen=True)
class Protocol:
    """What a protocol cell must record (``configs/study/protocol.yaml``).

    ``experiments``: per benchmark, the base recipe (``cpu``, ``cpu_metaworld``; a row of another head trains
    ``<base>_<head>``, ``cpu_metaworld_dda``, as the grid launches it), or per benchmark and row the row's own recipe. ``steps`` / ``demos``: optional pins per
    benchmark of the recorded training steps and demonstrations. ``methods``: the rows the protocol covers (empty: any).
    """

    layouts: str
    episodes_per_region: int
    regions: tuple[str, ...]
    experiments: Mapping[str, Any]
    steps: Mapping[str, int] = field(default_factory=dict)
    demos: Mapping[str, int] = field(default_factory=dict)
    methods: tuple[str, ...] = ()
    path: Path | None = None


def protocol_file() -> Path:
    """``<repo>/configs/study/protocol.yaml``."""
    return config_dir() / "study" / "protocol.yaml"


def load_protocol(path: str | Path | None = None) -> Protocol | None:
    """The protocol at ``path`` (default :func:`protocol_file`, the study's version 1) with its frozen recipes; None when
    the file does not exist (every cell is exploratory). ValueError naming the key when one is missing or wrong.

    The protocol file names the sealed layouts (``layouts.test``: ``family``, ``episodes_per_region``, ``regions``), the
    rows per benchmark and ``recipes_file``, the protocol's second commit (relative to the checkout), which holds
    ``experiments`` (per benchmark the base recipe, ``tabletop: cpu``, or per benchmark and row its own recipe,
    ``tabletop: {dp_none: protocol_v1_dp_none}``) and optional ``steps`` / ``demos`` pins per benchmark. Until that
    file exists the protocol has no recipe: every cell is exploratory ("no frozen recipe").
    """
    from omegaconf import OmegaConf

    p = Path(path) if path is not None else protocol_file()
    if not p.is_file():
        return None
    c: dict[str, Any] = OmegaConf.to_container(OmegaConf.load(p), resolve=True)  # type: ignore[assignment]
    test = (c.get("layouts") or {}).get("test") if isinstance(c.get("layouts"), Mapping) else None
    missing = [k for k in ("family", "episodes_per_region", "regions") if not isinstance(test, Mapping) or k not in test]
    if missing or not isinstance(c.get("benchmarks"), Mapping):
        raise ValueError(f"{p}: a protocol must give layouts.test (family, episodes_per_region, regions) and benchmarks; "
                         f"missing {missing or ['benchmarks']}")
    if test["family"] not in LAYOUTS:
        raise ValueError(f"{p}: layouts.test.family must be one of {list(LAYOUTS)}; got {test['family']!r}")
    bad = [r for r in test["regions"] if r not in EVAL_CAMERAS]
    if bad or not test["regions"]:
        raise ValueError(f"{p}: layouts.test.regions must be a non-empty subset of {list(EVAL_CAMERAS)}; got {test['regions']}")
    if int(test["episodes_per_region"]) < 1:
        raise ValueError(f"{p}: layouts.test.episodes_per_region must be >= 1; got {test['episodes_per_region']}")
    methods: list[str] = []
    for b in c["benchmarks"].values():
        for group in (b, *(v for v in b.values() if isinstance(v, Mapping))):
            methods += [m for m in group.get("rows", ()) if m not in methods]
    recipes: dict[str, Any] = {}
    if c.get("recipes_file"):
        rp = config_dir().parent / str(c["recipes_file"])
        if rp.is_file():
            recipes = OmegaConf.to_container(OmegaConf.load(rp), resolve=True)  # type: ignore[assignment]
            if not isinstance(recipes.get("experiments"), Mapping) or not recipes["experiments"]:
                raise ValueError(f"{rp}: experiments must map each benchmark to its recipe (tabletop: cpu); "
                                 f"got {recipes.get('experiments')!r}")
    return Protocol(str(test["family"]), int(test["episodes_per_region"]), tuple(test["regions"]),
                    dict(recipes.get("experiments") or {}), {k: int(v) for k, v in (recipes.get("steps") or {}).items()},
                    {k: int(v) for k, v in (recipes.get("demos") or {}).items()}, tuple(methods), p)


def expected_experiment(protocol: Protocol, benchmark: str, method: str) -> str | None:
    """The recipe a protocol cell of ``method`` on ``benchmark`` trains with (None: the protocol has none for it)."""
    base = protocol.experiments.get(benchmark)
    row = rows().get(method)
    if base is None or row is None:
        return None
    if isinstance(base, Mapping):  # a recipe per row (the search chose one per row)
        return None if base.get(method) is None else str(base[method])
    return row.experiment(str(base))


def plan_issues(result: Any, episodes_per_region: int, regions: Sequence[str]) -> list[str]:
    """Why a cell's ``result`` was not scored on the evaluation plan (layouts per region, regions); ``[]``: it was.
    The protocol's sealed cells and the search's validation cells are checked against their plans by this one test."""
    out = []
    if int(result.episodes_per_region) != int(episodes_per_region):
        out.append(f"{result.episodes_per_region} layouts per region, not {episodes_per_region}")
    lacking = [r for r in regions if r not in result.successes]
    if lacking:
        out.append(f"regions {lacking} not scored")
    return out


def protocol_issues(result: Any, benchmark: str, method: str, protocol: Protocol | None) -> list[str]:
    """Why a cell's ``result`` (:class:`argus_bench.evaluate.EvalResult`) is not a protocol cell; ``[]``: it is one."""
    if protocol is None:
        return ["no protocol file"]
    t: Mapping[str, Any] = result.timing or {}
    out = []
    if result.layouts != protocol.layouts:
        out.append(f"layouts {result.layouts}, not {protocol.layouts}")
    out += plan_issues(result, protocol.episodes_per_region, protocol.regions)
    if protocol.methods and method not in protocol.methods:
        out.append(f"method {method} not in the protocol")
    if not protocol.experiments:
        out.append("no frozen recipes yet (the protocol's recipes_file)")
    recipe = t.get("recipe")
    want = expected_experiment(protocol, benchmark, method)
    if not isinstance(recipe, Mapping):
        out.append("no recorded recipe")
    else:
        if want is None or recipe.get("experiment") != want:
            out.append(f"recipe {recipe.get('experiment')!r}, not {want!r}")
        if recipe.get("row") != method:
            out.append(f"row {recipe.get('row')!r}, not {method!r}")
        if recipe.get("overrides"):
            out.append(f"overrides {list(recipe['overrides'])}")
    for key, pins, rec in (("steps", protocol.steps, t.get("step")), ("demos", protocol.demos, t.get("train_demos"))):
        if benchmark in pins and rec != pins[benchmark]:
            out.append(f"{key} {rec}, not {pins[benchmark]}")
    commit = str(t.get("commit") or "")
    if not _SHA.match(commit) or t.get("dirty") is not False:
        out.append(f"training code not one clean commit (commit {commit or None}, dirty {t.get('dirty')})")
    return out


def split_protocol(cells: Sequence[Any], protocol: Protocol | None) -> tuple[list[Any], list[tuple[Any, list[str]]]]:
    """``cells`` (:class:`study.report.cells.Cell`) -> (protocol cells, [(exploratory cell, why), ...])."""
    ok, rest = [], []
    for c in cells:
        why = protocol_issues(c.result, c.benchmark, c.method, protocol)
        (rest.append((c, why)) if why else ok.append(c))
    return ok, rest
