"""The study runner: a cell trains, evaluates itself into its results file, is skipped once done,
and a cell killed after training resumes into its evaluation without training again."""

from __future__ import annotations

import json

import pytest

from study.grid import StudyCell, curve_file, grid, main, run_curves, run_study


def test_grid_order_and_bad_names():
    cells = grid(["pick_place"], ["fixed", "diverse"], ["dp_none", "dp_argus"], [0, 1])
    assert len(cells) == 8 and cells[0] == StudyCell("pick_place", "fixed", "dp_none", 0)
    assert {c.seed for c in cells[:4]} == {0}  # seed-major: a partial study is a complete table
    with pytest.raises(ValueError, match="methods must be among"):
        grid(["pick_place"], ["fixed"], ["dp_foo"], [0])
    with pytest.raises(ValueError, match="regimes must be among"):
        grid(["pick_place"], ["sideways"], ["dp_none"], [0])
    assert main(["seeds=x"]) == 2 and main(["colour=red"]) == 2 and main(["demos=many"]) == 2
    small = grid(["pick_place"], ["diverse"], ["dp_argus"], [0], demos=[25, None])
    assert [c.label for c in small] == ["diverse-25demos", "diverse"]
    cmd = small[0].command("cpu", "runs", "results")
    assert "dataset.generate.episodes=25" in cmd and "final_eval.results_file=results/pick_place/diverse-25demos/dp_argus/seed0.json" in cmd
    assert any(a.startswith("dataset.root=") and a.endswith("_25demos") for a in cmd)
    with pytest.raises(ValueError, match="demos must be positive"):
        grid(["pick_place"], ["diverse"], ["dp_argus"], [0], demos=[0])


def test_study_cell_runs_skips_and_resumes(bench_dataset_root, tmp_path):
    results, runs = tmp_path / "results", tmp_path / "runs"
    extra = ["dataset=bench", f"dataset.root={bench_dataset_root}", "env=bench", "steps=2", "save_freq=1", "keep_freq=2",
             "dataset.canonical.image_size=[32,32]", "final_eval.regions=[a]", "final_eval.episodes_per_region=1",
             "env.max_steps=3", "device=cpu"]
    cells = grid(["pick_place"], ["fixed"], ["dp_none"], [0])
    out = run_study(cells, "smoke", runs, results, extra=extra)
    assert len(out["done"]) == 1 and not out["failed"], (runs / "pick_place/fixed/dp_none/seed0/study.log").read_text()[-3000:]
    f = results / "pick_place" / "fixed" / "dp_none" / "seed0.json"
    res = json.loads(f.read_text())
    assert res["method"] == "dp_none" and set(res["successes"]) == {"a"} and res["timing"]["step"] == 2
    assert len(res["timing"]["config_hash"]) == 16 and res["timing"]["train_dataset"]["regime"] == "fixed"
    # done: skipped, nothing launched
    again = run_study(cells, "smoke", runs, results, extra=extra)
    assert again["skipped"] == cells and not again["todo"]
    # killed after its last checkpoint, before the results file: resumes into the evaluation only
    metrics = (runs / "pick_place/fixed/dp_none/seed0/metrics.jsonl").read_text()
    f.unlink()
    assert "resume=true" in cells[0].command("smoke", runs, results, extra)
    out = run_study(cells, "smoke", runs, results, extra=extra)
    assert len(out["done"]) == 1 and f.exists()
    assert (runs / "pick_place/fixed/dp_none/seed0/metrics.jsonl").read_text() == metrics  # no step trained twice
    assert json.loads(f.read_text())["successes"] == res["successes"]
    # the kept checkpoint (step 2) becomes a learning-curve point with its dataset passes
    cur = run_curves(cells, runs, results, episodes_per_region=1)
    assert len(cur["done"]) == 1 and not cur["failed"]
    point = json.loads(curve_file(results, cells[0], 2).read_text())
    frames = json.loads((bench_dataset_root / "meta" / "info.json").read_text())["total_frames"]
    assert point["timing"]["step"] == 2 and abs(point["timing"]["passes"] - 2 * 16 / frames) < 1e-9
    assert not run_curves(cells, runs, results, episodes_per_region=1)["done"]  # evaluated once


def test_demos_cells_take_the_experiments_root_and_stale_roots_are_refused(tmp_path):
    from omegaconf import OmegaConf

    from policies.build import check_generated

    ov = StudyCell("pick_place", "fixed", "dp_argus", 0, demos=25).dataset_overrides("cpu")
    assert ov == ["dataset.generate.episodes=25", "dataset.root=data/bench_pick_place_fixed_cpu64_25demos"]
    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "argus_bench.json").write_text(json.dumps({"config": {"task": "pick_place", "regime": "fixed", "episodes": 400,
                                                                          "seed": 0, "image_size": 64}}))
    dcfg = OmegaConf.create({"task": "pick_place", "regime": "fixed", "generate": {"kind": "bench", "episodes": 400, "image_size": 64}})
    check_generated(dcfg, root)  # the same generation: fine
    dcfg.generate.episodes = 25
    with pytest.raises(ValueError, match="generated with episodes=400; the config asks for episodes=25"):
        check_generated(dcfg, root)


def test_dda_cells_train_with_the_dda_recipe_on_the_same_data():
    """dda_* methods run ``experiment=<experiment>_dda`` (cpu_dda), on the dataset the DP cells of that regime use."""
    from study.grid import experiment_dataset_root

    cell = StudyCell("pick_place", "diverse", "dda_argus", 0)
    cmd = cell.command("cpu", "outputs/study", "results")
    assert "experiment=cpu_dda" in cmd and "policy=dda" in cmd and "preprocess=argus" in cmd
    assert StudyCell("pick_place", "diverse", "dp_argus", 0).experiment("cpu") == "cpu"
    assert experiment_dataset_root("cpu_dda", "pick_place", "diverse") == experiment_dataset_root("cpu", "pick_place", "diverse")
    assert StudyCell("pick_place", "diverse", "dda_none", 0, demos=25).dataset_overrides("cpu")[1] == \
        "dataset.root=data/bench_pick_place_diverse_cpu64_25demos"
