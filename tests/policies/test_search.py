"""The protocol's tuning search (``python -m study search``): stage 1's commands exactly as the running search
launches them, the decision rule on result files written here (a clear winner, ties under 2 points to fewer steps
/ the smaller image / the incumbent, an incomplete stage without a winner), later stages from the previous winner
as the files decide it, and a summary regenerated from the files alone."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import pytest
from conftest import REPO

from argus_bench.evaluate import EvalResult
from study.grid import StudyCell
from study.search import main, report, setting_overrides, stage_plan
from study.search_plan import Setting, cell_files, load_search, winners

PLAN = load_search()
S64 = Setting(64, 0.9, 3500)


def _dry(capsys, *args: str) -> list[str]:
    assert main(["dry_run=true", *args]) == 0
    return capsys.readouterr().out.splitlines()


def _line(lines: list[str], needle: str) -> list[str]:
    hit = [shlex.split(ln) for ln in lines if needle in ln]
    assert len(hit) == 1, (needle, lines)
    return hit[0]


def _expected(exp: str, task: str, bench_dir: str, method: str, seed: int, setting: str, res: Path, runs: Path,
              extra: list[str]) -> list[str]:
    run = runs / setting / bench_dir / task / "fixed" / method / f"seed{seed}"
    return [sys.executable, str(REPO / "train.py"), f"experiment={exp}", f"row={method}", f"dataset.task={task}",
            "dataset.regime=fixed", f"seed={seed}", f"method={method}", "final_eval.enabled=true",
            f"final_eval.results_file={res / setting / bench_dir / task / 'fixed' / method / f'seed{seed}.json'}",
            f"final_eval.lock={runs / setting / 'final_eval.lock'}", f"hydra.run.dir={run}", "progress=false", *extra]


def test_stage1_dry_run_commands_are_the_running_searchs(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("ARGUS_DATA_DIR", raising=False)
    res, runs = tmp_path / "search", Path("outputs/search")  # an empty results_dir: the committed search cells skip
    lines = _dry(capsys, "stage=image_size", "rows=dp_argus", f"results_dir={res}")
    common = ["final_eval.seed=1", "policy.crop_ratio=0.9", "dataset.canonical.crop_ratio=0.9"]
    # size 64 on both benchmarks: /work/notes/search.sh's overrides, nothing more
    s = "s64_crop0.9_steps3500"
    for exp, task, bdir in (("cpu", "pick_place", "."), ("cpu_metaworld", "pick-place-v3", "metaworld")):
        for seed in (0, 1):
            assert _line(lines, f"/{s}/{'' if bdir == '.' else 'metaworld/'}{task}/fixed/dp_argus/seed{seed}.json") == _expected(
                exp, task, bdir, "dp_argus", seed, s, res, runs,
                [*common, "dataset.canonical.image_size=[64,64]", "steps=3500"])
    # size 96: the demonstrations recorded at 96 px, in the experiment's own root renamed _cpu96
    s = "s96_crop0.9_steps3500"
    assert _line(lines, f"/{s}/pick_place/fixed/dp_argus/seed0.json") == _expected(
        "cpu", "pick_place", ".", "dp_argus", 0, s, res, runs,
        [*common, "dataset.canonical.image_size=[96,96]", "steps=3500", "dataset.generate.image_size=96",
         "dataset.default_root=data/tabletop_pick_place_fixed_cpu96"])
    assert _line(lines, f"/{s}/metaworld/pick-place-v3/fixed/dp_argus/seed1.json")[-2:] == [
        "dataset.generate.image_size=96", "dataset.default_root=data/metaworld_pick-place-v3_fixed_cpu96"]
    # 3 sizes x 2 cells x 2 seeds, seed-major; dp_argus (canonical view) has no framed64
    train = [ln for ln in lines if "train.py" in ln]
    assert len(train) == 12 and all("seed=0" in ln for ln in train[:6]) and not any("framed" in ln for ln in lines)


def test_framed64_trains_the_framed_preset_on_128_px_demonstrations(capsys):
    """framed64 (raw-camera rows only): the row's <preprocess>_framed preset on the demonstrations recorded at 128 px."""
    lines = _dry(capsys, "stage=image_size", "rows=dp_none,dp_rgbd", "results_dir=/nonexistent/search")
    assert sum("train.py" in ln for ln in lines) == 2 * 16  # 64, 96, 128, framed64 x 2 cells x 2 seeds, per row
    ov = setting_overrides(PLAN, Setting("framed64", 0.9, 3500), StudyCell("pick_place", "fixed", "dp_none", 0))
    assert ov[-3:] == ["preprocess=none_framed", "dataset.generate.image_size=128",
                       "dataset.default_root=data/tabletop_pick_place_fixed_cpu128"]
    assert "dataset.canonical.image_size=[64,64]" in ov
    ov = setting_overrides(PLAN, Setting("framed64", 0.9, 3500), StudyCell("pick-place-v3", "fixed", "dp_rgbd", 1))
    assert ov[-3:] == ["preprocess=rgbd_framed", "dataset.generate.image_size=128",
                       "dataset.default_root=data/metaworld_pick-place-v3_fixed_cpu128"]


def _write(res: Path, setting: Setting, method: str, total: int, drop: int = 0) -> None:
    """Every cell file of ``setting`` (2 cells x 2 seeds), ``total`` successes of the 240 episodes spread over them."""
    files = cell_files(PLAN, res, setting.name, method)
    slots = [(i, r) for i in range(len(files)) for r in PLAN.regions]  # 24 slots of 10 episodes
    per = {k: total // len(slots) + (1 if j < total % len(slots) else 0) for j, k in enumerate(slots)}
    for i, (cell, seed, path) in enumerate(files[: len(files) - drop]):
        r = EvalResult(cell.task, method, 10, {reg: per[(i, reg)] for reg in PLAN.regions},
                       timing={"eval_seed": 1, "step": setting.steps, "train_seconds": 600.0})
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r.to_dict()))


def test_a_clear_winner_and_ties_under_two_points(tmp_path):
    res = tmp_path / "search"
    _write(res, S64, "dp_argus", 120)                       # 50.0%
    _write(res, Setting(96, 0.9, 3500), "dp_argus", 125)    # 52.1%: 2.08 points above: not a tie
    _write(res, Setting(128, 0.9, 3500), "dp_argus", 110)
    first = winners(PLAN, res, "dp_argus")[0]
    assert first.winner == Setting(96, 0.9, 3500) and first.why == "the highest metric"
    _write(res, Setting(96, 0.9, 3500), "dp_argus", 124)    # 51.7%: 1.67 points: a tie, to the smaller image
    first = winners(PLAN, res, "dp_argus")[0]
    assert first.winner == S64 and first.why.endswith(": the smaller image")
    # crop: a tie goes to the incumbent (crop on); steps: to fewer steps
    _write(res, Setting(64, 1.0, 3500), "dp_argus", 124)
    _write(res, Setting(64, 0.9, 7000), "dp_argus", 124)
    ws = winners(PLAN, res, "dp_argus")
    assert [w.stage for w in ws] == ["image_size", "crop", "steps"]
    assert ws[1].winner == S64 and ws[1].why.endswith(": the incumbent")
    assert ws[2].winner == S64 and ws[2].why.endswith(": fewer steps")
    _write(res, Setting(64, 0.9, 7000), "dp_argus", 125)
    assert winners(PLAN, res, "dp_argus")[2].winner == Setting(64, 0.9, 7000)


def test_an_incomplete_stage_has_no_winner_and_blocks_the_next(tmp_path, capsys):
    res = tmp_path / "search"
    _write(res, S64, "dp_argus", 120)
    _write(res, Setting(96, 0.9, 3500), "dp_argus", 200, drop=1)
    _write(res, Setting(128, 0.9, 3500), "dp_argus", 110)
    ws = winners(PLAN, res, "dp_argus")
    assert len(ws) == 1 and ws[0].winner is None and ws[0].why == "incomplete (11/12 files)"
    with pytest.raises(ValueError, match="stage=crop for dp_argus starts from stage image_size's winner"):
        stage_plan(PLAN, "crop", ["dp_argus"], res)
    # a file from other layouts does not count
    bad = cell_files(PLAN, res, S64.name, "dp_argus")[0][2]
    d = json.loads(bad.read_text())
    d["timing"]["eval_seed"] = 0
    bad.write_text(json.dumps(d))
    assert "not validation cells" in winners(PLAN, res, "dp_argus")[0].why
    text, chosen, _ = report(PLAN, res)
    assert "no winner: incomplete" in text and "dp_argus" not in chosen


def test_later_stages_start_from_the_winner_in_the_files(tmp_path, capsys):
    res = tmp_path / "search"
    _write(res, S64, "dp_argus", 100)
    _write(res, Setting(96, 0.9, 3500), "dp_argus", 150)
    _write(res, Setting(128, 0.9, 3500), "dp_argus", 140)
    lines = _dry(capsys, "rows=dp_argus", f"results_dir={res}")  # no stage=: the first incomplete one (crop)
    train = [ln for ln in lines if "train.py" in ln]
    assert len(train) == 4  # s96_crop0.9 exists already: only crop 1.0 trains (2 cells x 2 seeds)
    assert all("/s96_crop1.0_steps3500/" in ln and "policy.crop_ratio=1.0" in ln and "dataset.generate.image_size=96" in ln
               for ln in train)
    groups, _ = stage_plan(PLAN, "crop", ["dp_argus"], res)
    assert sorted({g[0] for g in groups}) == ["s96_crop0.9_steps3500", "s96_crop1.0_steps3500"]


def test_the_summary_is_regenerated_from_the_files(tmp_path, capsys):
    res = tmp_path / "search"
    for m in PLAN.rows:
        _write(res, S64, m, 150)
        for s in (96, 128):
            _write(res, Setting(s, 0.9, 3500), m, 100)
    assert main(["report", f"results_dir={res}"]) == 0
    first = (res / "summary.md").read_text()
    assert first.startswith("# The tuning search") and "do not edit it" in first
    assert "| s64_crop0.9_steps3500 | 4/4 | 240 | 62.5% (150/240) |" in first
    assert "training cost: 12 cells, 2.00 h training (10.0 min per cell)" in first  # dp_argus: 3 settings x 4 cells
    assert "framed64" in first and "incomplete (12/16 files)" in first  # raw rows wait for their framed64 cells
    (res / "summary.md").unlink()
    assert main(["report", f"results_dir={res}"]) == 0
    assert (res / "summary.md").read_text() == first
    _write(res, Setting(128, 0.9, 3500), "dp_argus", 200)
    assert main(["decide", f"results_dir={res}"]) == 0
    assert (res / "summary.md").read_text() != first and "winner: s128_crop0.9_steps3500" in (res / "summary.md").read_text()
    assert "recipes to freeze" not in capsys.readouterr().out  # the raw rows are not done


def test_bad_arguments_exit_2_with_one_line(capsys):
    assert main(["stage=size"]) == 2
    assert "stage must be one of image_size, crop, steps, robust" in capsys.readouterr().err
    assert main(["rows=dp_kyc", "dry_run=true"]) == 2
    assert "rows must be among the search rows" in capsys.readouterr().err


def test_the_printed_recipe_trains_what_the_search_trained(tmp_path, monkeypatch):
    """A recipe file as ``search report`` prints it composes into the config of the search's own command (the
    validation seed aside): freezing the recipe changes nothing the search chose."""
    import shutil

    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from study.search import recipes_text

    monkeypatch.delenv("ARGUS_DATA_DIR", raising=False)
    win = Setting(96, 1.0, 7000)
    text = recipes_text(PLAN, {m: win for m in PLAN.rows}, None)
    head = "# configs/experiment/protocol_v1_dp_argus.yaml\n"
    body = text[text.index(head) + len(head):].split("\n\n# configs/")[0] + "\n"
    assert OmegaConf.create(text[: text.index("\n\n")]).experiments.tabletop.dp_argus == "protocol_v1_dp_argus"
    conf = tmp_path / "configs"
    shutil.copytree(REPO / "configs", conf)
    (conf / "experiment" / "protocol_v1_dp_argus.yaml").write_text(body)
    cell = StudyCell("pick_place", "fixed", "dp_argus", 0)
    search = [o for o in setting_overrides(PLAN, win, cell) if not o.startswith("final_eval.")]
    keys = ("steps", "policy", "dataset", "preprocess")
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        a = compose("train", overrides=["experiment=protocol_v1_dp_argus", "row=dp_argus", "dataset.task=pick_place"])
        b = compose("train", overrides=["experiment=cpu", "row=dp_argus", "dataset.task=pick_place", *search])
    assert {k: OmegaConf.to_container(a[k], resolve=True) if k != "steps" else a[k] for k in keys} == \
        {k: OmegaConf.to_container(b[k], resolve=True) if k != "steps" else b[k] for k in keys}
    assert a.dataset.root == "data/tabletop_pick_place_fixed_cpu96" and a.steps == 7000


def test_the_robust_stage_starts_from_dp_argus_choice_and_scores_the_metrics_faults(tmp_path, capsys):
    res = tmp_path / "search"
    with pytest.raises(ValueError, match="stage=robust starts from dp_argus's chosen recipe"):
        stage_plan(PLAN, "robust", [], res)
    for s in (S64, Setting(96, 0.9, 3500), Setting(128, 0.9, 3500), Setting(64, 1.0, 3500), Setting(64, 0.9, 7000)):
        _write(res, s, "dp_argus", 150 if s == S64 else 100)
    lines = _dry(capsys, "stage=robust", f"results_dir={res}")
    train = [ln for ln in lines if "train.py" in ln]
    evals = [ln for ln in lines if "eval.py" in ln]
    assert len(train) == 4 and len(evals) == 4 * 4  # 2 options x 2 seeds; each: extrinsic 2, 3, depth 1, dropout 2
    one = _line(train, "/robust/s64_crop0.9_steps3500_ext1.0-1.0_depth1/pick_place/fixed/dp_argus_robust/seed0.json")
    assert one[-2:] == ["preprocess.augment.extrinsic=[{translation_cm:1.0,rotation_deg:1.0}]",
                        "preprocess.augment.depth=[{noise:1,holes:0.01}]"]
    ev = _line(evals, "ext2.0-2.0_depth2/pick_place/fixed/dp_argus_robust/faults/seed1_extrinsic3.json")
    assert {"fault=extrinsic", "fault.severity=3", "env.seed=1", "env.episodes_per_region=10"} <= set(ev)
