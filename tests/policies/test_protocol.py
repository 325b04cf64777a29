"""The protocol machinery: sealed cells live apart, only protocol cells make the headline tables, and their
intervals come from a crossed bootstrap over seeds and layouts (closed-form cases and the committed report)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, compose_train

from argus_bench.evaluate import EVAL_CAMERAS, EvalResult, eval_seeds
from study.protocol import family_cell_path, load_protocol, protocol_issues, split_protocol
from study.report.cells import load_cells
from study.report.intervals import crossed_bootstrap, episode_array, percentile_interval

PROTOCOL = REPO / "tests" / "data" / "protocol.yaml"
SHA = "0123456789abcdef0123456789abcdef01234567"
TASK = "pick-place-v3"


def rng():
    return np.random.default_rng(0)


# -- the crossed bootstrap -------------------------------------------------------------------------------------------

def test_all_success_gives_one_and_identical_methods_differ_by_exactly_zero():
    x = np.ones((3, 6, 30))
    reps = crossed_bootstrap({"a": x}, {"a": (0, 1, 2)}, shared_layouts=False, rng=rng(), replicates=2000)["a"]
    assert reps.shape == (2000, 6) and percentile_interval(reps.mean(1)) == (1.0, 1.0)
    y = (np.random.default_rng(1).random((3, 6, 30)) < 0.6).astype(float)
    for shared in (True, False):
        r = crossed_bootstrap({"dp_argus": y, "dp_none": y.copy()}, {"dp_argus": (0, 1, 2), "dp_none": (0, 1, 2)},
                              shared_layouts=shared, rng=rng(), replicates=2000)
        assert np.array_equal(r["dp_argus"], r["dp_none"])  # the same seeds and layouts drawn: a difference of exactly 0
        assert percentile_interval((r["dp_argus"] - r["dp_none"]).mean(1)) == (0.0, 0.0)


def test_one_seed_one_region_is_the_binomial_bootstrap():
    """Resampling K layouts of a rate p: the replicates' variance is p (1 - p) / K."""
    x = np.zeros((1, 1, 40))
    x[0, 0, :10] = 1.0  # p = 0.25
    reps = crossed_bootstrap({"m": x}, {"m": (0,)}, shared_layouts=True, rng=rng(), replicates=10_000)["m"][:, 0]
    assert reps.mean() == pytest.approx(0.25, abs=0.005)
    assert reps.var() == pytest.approx(0.25 * 0.75 / 40, rel=0.05)


def test_seeds_are_resampled_with_replacement():
    """Two seeds, one always succeeding and one never: the resampled mean is 0, 1/2 or 1 with odds 1:2:1."""
    x = np.stack([np.ones((5, 10)), np.zeros((5, 10))])
    m = crossed_bootstrap({"m": x}, {"m": (0, 1)}, shared_layouts=False, rng=rng(), replicates=10_000)["m"].mean(1)
    vals, counts = np.unique(np.round(m, 6), return_counts=True)
    assert vals.tolist() == [0.0, 0.5, 1.0]
    assert counts / counts.sum() == pytest.approx([0.25, 0.5, 0.25], abs=0.02)


def test_shared_layouts_widen_the_interval_against_independent_regions():
    """Layout k that is hard in one region is hard in all (the shared family): drawing k once for every region keeps
    that correlation, and the interval of the (a)-(e) mean is about sqrt(5) times the per-region bootstrap's."""
    good = (np.arange(30) < 18).astype(float)  # 60% of the layouts succeed, whatever the region
    x = np.broadcast_to(good, (2, 5, 30)).copy()
    width = {}
    for shared in (True, False):
        m = crossed_bootstrap({"m": x}, {"m": (0, 1)}, shared_layouts=shared, rng=rng(), replicates=10_000)["m"].mean(1)
        lo, hi = percentile_interval(m)
        width[shared] = hi - lo
    assert width[True] > 1.8 * width[False], width
    assert width[True] / width[False] == pytest.approx(np.sqrt(5), rel=0.2)


def test_the_bootstrap_is_reproducible_and_refuses_bad_arms():
    x = (np.random.default_rng(2).random((2, 6, 30)) < 0.5).astype(float)
    a = crossed_bootstrap({"m": x}, {"m": (0, 1)}, shared_layouts=False, rng=rng(), replicates=500)["m"]
    b = crossed_bootstrap({"m": x}, {"m": (0, 1)}, shared_layouts=False, rng=rng(), replicates=500)["m"]
    assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="one R and K"):
        crossed_bootstrap({"m": x, "n": x[:, :5]}, {"m": (0, 1), "n": (0, 1)}, shared_layouts=False, rng=rng())
    with pytest.raises(ValueError, match="missing"):
        episode_array([{"region": "a", "k": 0, "success": True}], ["a"], 2)


# -- protocol cells --------------------------------------------------------------------------------------------------

def write_cell(results: Path, method: str, seed: int, rate: dict[str, float] | float, *, regime: str = "fixed",
               layouts: str = "sealed", experiment: str = "cpu_metaworld", overrides: tuple[str, ...] = (),
               commit: str = SHA, dirty: bool | None = False, K: int = 30, task: str = TASK) -> Path:
    """A cell file as final_eval writes it: the first round(rate * K) layouts of each region succeed."""
    eps, succ = [], {}
    for r in EVAL_CAMERAS:
        n = round((rate[r] if isinstance(rate, dict) else rate) * K)
        succ[r] = n
        for k in range(K):
            so, sc = eval_seeds(0, r, k, layouts)
            eps.append({"region": r, "k": k, "object_seed": so, "camera_seed": sc, "success": k < n, "steps": 1})
    timing = {"machine": "cpu: test", "step": 3500, "commit": commit, "dirty": dirty, "config_hash": "abc", "passes": 40.0,
              "recipe": {"experiment": experiment, "row": method, "overrides": list(overrides)}, "eval_seed": 0}
    res = EvalResult(TASK, method, K, succ, eps, [], timing, layouts)
    dest = family_cell_path(results, task, regime, method, seed, layouts)
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(res.to_json())
    return dest


def test_only_cells_that_meet_the_protocol_are_protocol_cells(tmp_path):
    proto = load_protocol(PROTOCOL)
    good = write_cell(tmp_path, "dp_argus", 0, 0.8)
    write_cell(tmp_path, "dp_argus", 1, 0.8, experiment="cpu")                              # another recipe
    write_cell(tmp_path, "dp_argus", 2, 0.8, overrides=("steps=100",))                      # the recipe, changed
    write_cell(tmp_path, "dp_none", 0, 0.2, commit=SHA + "+dirty", dirty=True)              # uncommitted code
    write_cell(tmp_path, "dp_none", 1, 0.2, dirty=None)                                     # no dirty flag recorded
    write_cell(tmp_path, "dp_none", 2, 0.2, K=10, layouts="shared")                         # the old layouts
    cells = load_cells(tmp_path, ("shared", "sealed"))
    assert len(cells) == 6
    ok, rest = split_protocol(cells, proto)
    assert [c.path for c in ok] == [good]
    why = {(c.method, c.seed): " ".join(w) for c, w in rest}
    assert "recipe 'cpu', not 'cpu_metaworld'" in why["dp_argus", 1]
    assert "overrides ['steps=100']" in why["dp_argus", 2]
    assert "not one clean commit" in why["dp_none", 0] and "not one clean commit" in why["dp_none", 1]
    assert "layouts shared, not sealed" in why["dp_none", 2] and "10 layouts per region" in why["dp_none", 2]
    assert protocol_issues(ok[0].result, "metaworld", "dp_argus", None) == ["no protocol file"]
    assert load_protocol(tmp_path / "none.yaml") is None


def test_the_report_heads_with_protocol_cells_and_files_the_rest_as_exploratory(tmp_path):
    from study.report.cli import EXPLORATORY, study_report

    res = tmp_path / "results"
    for s in (0, 1):
        write_cell(res, "dp_argus", s, {"fixed": 1.0, "a": 0.9, "b": 0.8, "c": 0.8, "d": 0.7, "e": 0.7})
        write_cell(res, "dp_none", s, {"fixed": 0.9, "a": 0.5, "b": 0.1, "c": 0.0, "d": 0.0, "e": 0.0})
        write_cell(res, "dp_argus", s, 0.9, regime="diverse")
        write_cell(res, "dp_none", s, 0.3, regime="diverse")
    write_cell(res, "dp_argus", 2, 0.1, dirty=True)  # a dirty sealed cell: exploratory, in a table of its own
    write_cell(res, "dp_argus", 0, 0.5, layouts="shared", K=10)
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- study:start (python -m study report) -->\nold\n<!-- study:end -->\n")
    md, _ = study_report(res, tmp_path / "docs" / "results.md", readme=readme, protocol=PROTOCOL)
    text = md.read_text()
    block = readme.read_text()
    assert "(protocol cells)" in block and "90% [85–95]" in block and "old" not in block  # the same numbers as the doc
    proto, explo = text.split("\n" + EXPLORATORY + "\n")
    assert proto.count("Intervals (protocol tables)") == 1 and "Intervals (protocol tables)" not in explo
    first = proto.index("### Meta-World v3, fixed regime")
    assert first < proto.index("### Meta-World v3, diverse regime") < proto.index("against the goal") < proto.index("### Per task")
    assert "extrapolation to viewpoints never seen" in proto and "learning from many viewpoints" in proto
    assert "reads sensor depth" in proto and "reads RGB only" in proto
    # fixed: plain DP at 2.5% over (b)-(e): the paired difference is judged, not the ratio; diverse: the ratio (3x)
    fixed_row = next(l for l in proto.splitlines() if l.startswith(f"| {TASK} | fixed |"))
    diverse_row = next(l for l in proto.splitlines() if l.startswith(f"| {TASK} | diverse |"))
    assert "paired difference" in fixed_row and fixed_row.endswith("| met |"), fixed_row
    assert "ratio 3.0x" in diverse_row and diverse_row.endswith("| open |"), diverse_row
    assert "seed2.json" not in proto.split("### Protocol files")[1].split("Cells of other")[0]
    assert "dirty True" in proto  # the dirty cell and why it is not a protocol cell
    assert "## pick-place-v3, fixed, sealed layouts regime" in explo and "## pick-place-v3, fixed regime" in explo
    assert "| DP + ARGUS (canonical view); reads sensor depth | 1 | 0,1 | 90% [77–100] | 90% [85–95] | 90% [84–95] | 3.0x [" in proto


def test_with_no_protocol_cells_the_report_is_the_committed_one_under_exploratory(tmp_path, monkeypatch):
    """The committed results (no sealed cell among them) with the fixture protocol: one line says there are no protocol
    cells, and the exploratory section is docs/results.md's as committed."""
    from study.report.cli import EXPLORATORY, study_report

    monkeypatch.chdir(REPO)  # the file listing names the cells as the report run from the checkout does
    md, _ = study_report("results", tmp_path / "results.md", protocol=PROTOCOL)
    text = md.read_text()
    proto, explo = text.split("\n" + EXPLORATORY, 1)
    committed = (REPO / "docs" / "results.md").read_text()
    assert explo == committed.split("\n" + EXPLORATORY, 1)[1]  # docs/results.md as committed, below its protocol part
    proto, faults = proto.split("## Protocol\n", 1)[1].split("## Faults\n")
    assert [l for l in proto.splitlines() if l] == [next(l for l in proto.splitlines() if l.startswith("No protocol cells yet"))]
    assert [l for l in faults.splitlines() if l] == [next(l for l in faults.splitlines() if l.startswith("No fault files yet"))]


# -- the grid's sealed cells -----------------------------------------------------------------------------------------

def test_sealed_cells_live_apart_and_an_old_file_neither_skips_nor_is_overwritten(tmp_path, capsys):
    from study.grid import StudyCell, grid, main, run_study

    old = tmp_path / "results" / "metaworld" / TASK / "fixed" / "dp_argus" / "seed0.json"
    old.parent.mkdir(parents=True)
    old.write_text("{}")
    cells = grid([TASK], ["fixed"], ["dp_argus"], [0], benchmark="metaworld", layouts="sealed")
    c = cells[0]
    assert c.results_file(tmp_path / "results") == tmp_path / "results" / "sealed" / "metaworld" / TASK / "fixed" / "dp_argus" / "seed0.json"
    assert c.run_dir("outputs/study") == Path("outputs/study/sealed/metaworld") / TASK / "fixed" / "dp_argus" / "seed0"
    out = run_study(cells, results_dir=tmp_path / "results", dry_run=True)
    assert out["todo"] == cells and out["skipped"] == []
    shared = StudyCell(TASK, "fixed", "dp_argus", 0)
    assert run_study([shared], results_dir=tmp_path / "results", dry_run=True)["skipped"] == [shared]  # the old one still is
    cmd = c.command("cpu", "outputs/study", tmp_path / "results")
    assert "final_eval.layouts=sealed" in cmd and "final_eval.episodes_per_region=30" in cmd
    assert "final_eval.layouts=sealed" not in shared.command("cpu", "outputs/study", tmp_path / "results")
    assert old.read_text() == "{}"
    capsys.readouterr()
    assert main([f"results_dir={tmp_path / 'results'}", "benchmark=metaworld", f"tasks={TASK}", "regimes=fixed",
                 "methods=dp_argus", "layouts=sealed", "dry_run=true"]) == 0
    assert "results/sealed/metaworld" in capsys.readouterr().out
    with pytest.raises(ValueError, match="layouts must be one of"):
        grid([TASK], ["fixed"], ["dp_argus"], [0], benchmark="metaworld", layouts="validation")


def test_the_recipe_record_keeps_only_overrides_that_change_the_recipe():
    from hydra.core.hydra_config import HydraConfig

    from runner.provenance import recipe_record

    compose_train(["experiment=cpu_metaworld", "row=dp_argus", f"dataset.task={TASK}", "dataset.regime=fixed", "seed=1",
                   "method=dp_argus", "final_eval.enabled=true", "final_eval.layouts=sealed", "progress=false", "torch_threads=1",
                   "steps=100"])
    hc = HydraConfig.get()
    rec = recipe_record(hc.runtime.choices, list(hc.overrides.task))
    assert rec == {"experiment": "cpu_metaworld", "row": "dp_argus", "overrides": ["steps=100"]}
    assert json.loads(json.dumps(rec)) == rec


def test_a_sealed_cell_trains_through_train_py_and_records_what_the_report_checks(bench_dataset_root, tmp_path):
    """python -m study run layouts=sealed, end to end on a tiny run: the cell file is the sealed family's, scored on
    its layouts, and records the recipe train.py was composed from (the extra overrides: not the protocol's), the
    commit and its dirty flag."""
    from study.grid import grid, run_study

    results, runs = tmp_path / "results", tmp_path / "runs"
    extra = ["dataset=tabletop", f"dataset.root={bench_dataset_root}", "env=tabletop", "steps=2", "save_freq=2",
             "dataset.canonical.image_size=[32,32]", "final_eval.regions=[fixed,a]", "final_eval.episodes_per_region=1",
             "env.max_steps=2", "env.videos_per_region=0", "device=cpu"]
    cells = grid(["pick_place"], ["fixed"], ["dp_none"], [0], layouts="sealed")
    out = run_study(cells, "smoke", runs, results, extra=extra)
    log = runs / "sealed" / "pick_place" / "fixed" / "dp_none" / "seed0" / "study.log"
    assert len(out["done"]) == 1 and not out["failed"], log.read_text()[-3000:]
    d = json.loads((results / "sealed" / "pick_place" / "fixed" / "dp_none" / "seed0.json").read_text())
    assert d["layouts"] == "sealed" and not (results / "pick_place").exists()
    assert [(e["object_seed"], e["camera_seed"]) for e in d["episodes"]] == [eval_seeds(0, r, 0, "sealed") for r in ("fixed", "a")]
    t = d["timing"]
    assert t["recipe"] == {"experiment": "smoke", "row": "dp_none", "overrides": ["dataset=tabletop", "steps=2",
                                                                                    "dataset.canonical.image_size=[32,32]"]}
    assert isinstance(t["dirty"], bool) and t["dirty"] == (t["commit"] is None or t["commit"].endswith("+dirty"))
    cell = load_cells(results, "sealed")[0]
    why = protocol_issues(cell.result, cell.benchmark, cell.method, load_protocol(PROTOCOL))
    assert any(w.startswith("recipe 'smoke'") for w in why) and any(w.startswith("overrides") for w in why)
