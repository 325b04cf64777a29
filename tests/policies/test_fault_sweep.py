"""The fault sweep (``python -m study faults``): its commands and files, skipping and missing checkpoints, one tiny cell end
to end through eval.py; and the report's Faults section from synthetic files with known answers (retention exactly 1
where the faulted run is the clean one, its paired interval [1, 1])."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import pytest

from conftest import REPO

from argus_bench.evaluate import EVAL_CAMERAS, EvalResult, eval_seeds, portable_path
from study.faults import FAULT_CELLS, fault_cells, main, run_faults, sweep
from study.grid import grid, run_study
from study.report.faults import _retention, build_fault_panels, faults_markdown, load_fault_files
from study.report.intervals import percentile_interval
from study.rows import label, rows

TASK = "pick_place"


def _touch_checkpoint(runs: Path, method: str, seed: int = 0, regime: str = "fixed", bench: str = "") -> Path:
    ck = runs / "sealed" / bench / (TASK if not bench else "pick-place-v3") / regime / method / f"seed{seed}" / "checkpoints" / "last.pt"
    ck.parent.mkdir(parents=True, exist_ok=True)
    ck.write_bytes(b"")  # the dry run never loads it
    return ck


def _expected(runs: Path, results: Path, method: str, fault: str, level: int, bench: str = "", task: str = TASK) -> str:
    cell = Path("sealed") / bench / task / "fixed" / method / "seed0"
    cmd = [sys.executable, str(REPO / "eval.py"), f"checkpoint={runs / cell / 'checkpoints' / 'last.pt'}", "env.layouts=sealed",
           "env.seed=0", "env.episodes_per_region=10", "env.regions=[fixed,a,b,c,d,e]", f"fault={fault}", f"fault.severity={level}",
           f"method={method}", "env.videos_per_region=0", "progress=false", f"hydra.run.dir={runs / cell / 'eval_faults' / f'{fault}_{level}'}"]
    dest = results / "faults" / bench / task / "fixed" / method / "seed0" / f"{fault}_{level}.json"
    return f"{shlex.join(cmd)}  # -> {dest}"


def test_the_dry_run_lists_the_commands_and_files_skips_done_ones_and_reports_missing_checkpoints(tmp_path, capsys):
    runs, results = tmp_path / "runs", tmp_path / "results"
    for m in ("dp_argus", "dp_none"):
        _touch_checkpoint(runs, m)
    args = [f"runs_dir={runs}", f"results_dir={results}", "regimes=fixed", "methods=dp_argus,dp_none", "seeds=0", "faults=dropout",
            "dry_run=true"]
    assert main(args) == 0
    out = capsys.readouterr().out.splitlines()
    want = [_expected(runs, results, m, f, k) for m in ("dp_argus", "dp_none") for f, k in (("none", 0), ("dropout", 1), ("dropout", 2))]
    assert out[:-1] == want and out[-1].startswith("0 fault evaluation(s) done, 0 skipped")
    # a file that exists is skipped; a cell without its checkpoint is one line, and none of its runs is listed
    done = results / "faults" / TASK / "fixed" / "dp_argus" / "seed0" / "dropout_1.json"
    done.parent.mkdir(parents=True)
    done.write_text("{}")
    (runs / "sealed" / TASK / "fixed" / "dp_none" / "seed0" / "checkpoints" / "last.pt").unlink()
    assert main(args) == 0
    out = capsys.readouterr().out.splitlines()
    ck = runs / "sealed" / TASK / "fixed" / "dp_none" / "seed0" / "checkpoints" / "last.pt"
    assert out == [f"no checkpoint: {TASK} fixed dp_none seed0 ({portable_path(ck)}): skipped", want[0], want[2],
                   "0 fault evaluation(s) done, 1 skipped (files exist), 1 cell(s) without a checkpoint, 0 failed"]
    assert done.read_text() == "{}"
    # levels=0,2: the clean run and level 2 of each fault named; Meta-World cells under faults/metaworld/
    _touch_checkpoint(runs, "dp_argus", bench="metaworld")
    assert main([f"runs_dir={runs}", f"results_dir={results}", "benchmark=metaworld", "methods=dp_argus", "seeds=0",
                 "faults=extrinsic,dropout", "levels=0,2", "dry_run=true"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[:-1] == [_expected(runs, results, "dp_argus", f, k, "metaworld", "pick-place-v3")
                        for f, k in (("none", 0), ("extrinsic", 2), ("dropout", 2))]


def test_the_default_sweep_is_the_issues_cells_at_every_level_and_bad_arguments_are_one_line(capsys):
    cells, absent = fault_cells("tabletop")
    have = [m for m in FAULT_CELLS["tabletop"]["methods"] if m in rows()]
    assert absent == [m for m in FAULT_CELLS["tabletop"]["methods"] if m not in rows()]
    assert cells == grid([TASK], ["fixed", "diverse"], have, [0, 1, 2], layouts="sealed")
    runs = sweep(cells)
    assert len(runs) == len(cells) * (1 + 4 + 3 + 4 + 2)  # clean + configs/fault/'s levels
    assert [(r.fault, r.level) for r in runs[:3]] == [("none", 0), ("extrinsic", 1), ("extrinsic", 2)]
    mw, absent = fault_cells("metaworld")
    assert {(c.task, c.regime, c.method) for c in mw} == {("pick-place-v3", "fixed", m) for m in ("dp_argus", "dp_argus_robust", "dp_none")}
    for bad, says in ((["levels=3", "faults=dropout"], "levels must be in 0..2 for fault dropout"),
                      (["faults=none"], "faults must be a non-empty subset of"), (["episodes_per_region=31"], "in 1..30"),
                      (["methods=dp_nothing"], "methods must be among"), (["benchmark=stack"], "benchmark must be one of"),
                      (["seeds=-1"], "seeds must be")):
        assert main([*bad, "dry_run=true"]) == 2, bad
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and says in err, (bad, err)


@pytest.mark.slow  # ~40 s: trains a checkpoint and runs eval.py twice (make test-slow)
def test_one_tiny_cell_end_to_end(bench_dataset_root, tmp_path):
    """A 2-step smoke checkpoint where the sealed cell's lives, swept at dropout levels 0 and 2 on one layout per region."""
    results, runs = tmp_path / "results", tmp_path / "runs"
    extra = ["dataset=tabletop", f"dataset.root={bench_dataset_root}", "env=tabletop", "steps=2", "save_freq=2",
             "dataset.canonical.image_size=[32,32]", "final_eval.regions=[a]", "final_eval.episodes_per_region=1",
             "env.max_steps=2", "env.videos_per_region=0", "device=cpu", "torch_threads=1"]
    cells = grid([TASK], ["fixed"], ["dp_none"], [0], layouts="sealed")
    trained = run_study(cells, "smoke", runs, results, extra=extra)
    run_dir = runs / "sealed" / TASK / "fixed" / "dp_none" / "seed0"
    assert len(trained["done"]) == 1, (run_dir / "study.log").read_text()[-3000:]
    todo = sweep(cells, ["dropout"], [0, 2])
    out = run_faults(todo, runs, results, episodes_per_region=1, extra=["env.max_steps=3", "device=cpu"])
    assert len(out["done"]) == 2 and not out["failed"], (run_dir / "faults.log").read_text()[-3000:]
    folder = results / "faults" / TASK / "fixed" / "dp_none" / "seed0"
    assert sorted(p.name for p in folder.iterdir()) == ["dropout_2.json", "none_0.json"]
    seeds = [eval_seeds(0, r, 0, "sealed") for r in EVAL_CAMERAS]
    for name, fault, severity in (("none_0", {"name": "none", "level": 0, "severity": None}, None),
                                  ("dropout_2", {"name": "dropout", "level": 2, "severity": {"fraction": 1.0}}, {"fraction": 1.0})):
        d = json.loads((folder / f"{name}.json").read_text())
        assert (d["task"], d["regime"], d["method"], d["seed"], d["benchmark"]) == (TASK, "fixed", "dp_none", 0, "tabletop")
        assert d["fault"] == fault and d["level"] == fault["level"] and d["severity"] == severity
        assert d["episodes_per_region"] == 1 and d["layouts"] == "sealed" and set(d["successes"]) == set(EVAL_CAMERAS)
        assert [(e["object_seed"], e["camera_seed"]) for e in d["episodes"]] == seeds  # the sealed layouts k = 0
        assert all(e["steps"] <= 3 for e in d["episodes"]) and d["timing"]["step"] == 2
        assert not Path(d["checkpoint"]).is_absolute() and d["checkpoint"].endswith("sealed/pick_place/fixed/dp_none/seed0/checkpoints/last.pt")
        assert not Path(d["timing"]["checkpoint"]).is_absolute()
    dropped = [e["fault"]["dropped"] for e in json.loads((folder / "dropout_2.json").read_text())["episodes"]]
    assert len(dropped) == 6 and set(dropped) <= {"cam0", "cam1"}
    again = run_faults(todo, runs, results, episodes_per_region=1)
    assert again["skipped"] == todo and not again["todo"] and not again["done"]
    assert [f.fault for f in load_fault_files(results)] == ["dropout", "none"]


# -- the report's Faults section -------------------------------------------------------------------------------------

def write_fault(results: Path, method: str, seed: int, regime: str, fault: str, level: int, n: int, K: int = 10,
                severity=None, drop: tuple[str, int] | None = None) -> Path:
    """A sweep file: the first ``n`` layouts of each region succeed (``drop``: that episode left out)."""
    eps = [{"region": r, "k": k, "object_seed": so, "camera_seed": sc, "success": k < n, "steps": 1, "final_state": [0.0] * 5}
           for r in EVAL_CAMERAS for k in range(K) for so, sc in [eval_seeds(0, r, k, "sealed")] if (r, k) != drop]
    res = EvalResult(TASK, method, K, {r: min(n, K) for r in EVAL_CAMERAS}, eps, [], {"step": 3500}, "sealed",
                     {"name": fault, "level": level, "severity": severity})
    dest = results / "faults" / TASK / regime / method / f"seed{seed}" / f"{fault}_{level}.json"
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(json.dumps({**res.to_dict(), "regime": regime, "seed": seed, "level": level, "severity": severity}))
    return dest


SEV = {("extrinsic", 2): {"translation_cm": 1.0, "rotation_deg": 1.0}, ("extrinsic", 3): {"translation_cm": 2.0, "rotation_deg": 2.0},
       ("depth", 1): {"noise": 1, "holes": 0.01}, ("dropout", 2): {"fraction": 1.0}}


def test_the_faults_section_from_files_with_known_answers(tmp_path):
    results = tmp_path / "results"
    # no fault files: one line
    assert faults_markdown(results, tmp_path / "x.png") == [
        "## Faults", "", "No fault files yet (`python -m study faults`, files under `faults/` of the results).", ""]
    # DP + ARGUS at 8/10 clean; under extrinsic 2, depth 1 and dropout 2 exactly its clean episodes, under extrinsic 3 half
    for regime in ("fixed", "diverse"):
        for s in (0, 1, 2):
            write_fault(results, "dp_argus", s, regime, "none", 0, 8)
            for (f, l), sev in SEV.items():
                write_fault(results, "dp_argus", s, regime, f, l, 4 if (f, l) == ("extrinsic", 3) else 8, severity=sev)
            write_fault(results, "dp_none", s, regime, "none", 0, 2)
            write_fault(results, "dp_none", s, regime, "dropout", 2, 1, severity=SEV["dropout", 2])
    files = load_fault_files(results)
    assert len(files) == 2 * 3 * (5 + 2) and all(f.complete for f in files)
    panels = build_fault_panels(files, replicates=2000)
    same = _retention(panels, "dp_argus", "extrinsic", 2)  # pooled over both regimes: 300 paired episodes
    assert same[0] == 1.0 and percentile_interval(same[1]) == (1.0, 1.0) and same[2] == 300
    half = _retention(panels, "dp_argus", "extrinsic", 3)
    assert half[0] == 0.5 and percentile_interval(half[1])[0] < 0.5 < percentile_interval(half[1])[1]
    assert _retention(panels[:1], "dp_none", "dropout", 2)[0] == 0.5 and _retention(panels, "dp_none", "extrinsic", 2) is None
    chart = tmp_path / "docs" / "results_faults.png"
    text = "\n".join(faults_markdown(results, chart, replicates=2000))
    assert chart.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "![success under faults](results_faults.png)" in text
    assert "keeps >= 90% under extrinsic level 2 (1 cm, 1°): keeps 100% [100–100] over 300 paired episodes: **met**" in text
    assert "keeps >= 70% under extrinsic level 3 (2 cm, 2°): keeps 50% [" in text and text.count("**missed**") == 1
    assert "under depth level 1 (noise ×1, holes 1%): keeps 100% [100–100] over 300 paired episodes: **met**" in text
    assert "under dropout level 2 (one camera out 100%): keeps 100% [100–100]" in text
    assert next(l for l in text.splitlines() if l.startswith(f"- {label('dp_argus_robust')} no worse")).endswith("not run: **open**")
    extrinsic = text.split("### extrinsic")[1].split("### ")[0]
    assert "| task, regime | method | seeds | clean | level 2 (1 cm, 1°) | level 3 (2 cm, 2°) |" in extrinsic
    row = next(l for l in extrinsic.splitlines() if l.startswith("| pick_place, fixed | DP + ARGUS (canonical view) | 0,1,2 | 80% ["))
    assert row.count("keeps 100% [100–100]") == 1 and row.count("keeps 50% [") == 1 and row.count("; 40% [") == 0
    assert "| pick_place, diverse | DP (raw cameras) | 0,1,2 | 20% [" in text and "10% [" in text
    crash = next(l for l in text.splitlines() if l.startswith("- No fault at any level"))
    assert crash.endswith("**open**") and "every file complete" in crash  # levels not swept yet
    # a file that lacks an episode's result: no table uses it, and the crash goal is missed
    write_fault(results, "dp_none", 0, "fixed", "dropout", 1, 1, severity={"fraction": 0.2}, drop=("c", 3))
    text = "\n".join(faults_markdown(results, chart, replicates=200))
    crash = next(l for l in text.splitlines() if l.startswith("- No fault at any level"))
    assert crash.endswith("**missed**") and "dropout_1.json" in crash and "level 1 (one camera out 20%)" not in text


def test_the_report_carries_the_faults_section_between_protocol_and_exploratory(tmp_path):
    from study.report.cli import EXPLORATORY, study_report

    from test_protocol import PROTOCOL, write_cell

    res = tmp_path / "results"
    write_cell(res, "dp_argus", 0, 0.8, dirty=True)  # one (exploratory) cell file: the report needs one
    for f, l, n in (("none", 0, 8), ("dropout", 2, 8)):
        write_fault(res, "dp_argus", 0, "fixed", f, l, n, severity=SEV.get((f, l)))
    md, _ = study_report(res, tmp_path / "docs" / "results.md", protocol=PROTOCOL)
    text = md.read_text()
    assert text.index("## Protocol") < text.index("## Faults") < text.index(EXPLORATORY)
    assert (tmp_path / "docs" / "results_faults.png").is_file()
    assert "| pick_place, fixed | DP + ARGUS (canonical view) | 0 | 80% [" in text and "keeps 100% [100–100]" in text
