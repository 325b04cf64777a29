"""The study layer: its rows are configs (configs/row/) that compose with train.py's; the grid runner (a cell
trains, evaluates itself into its results file, is skipped once done, and a cell killed after training resumes
into its evaluation without training again); ``python -m study <tool>`` and its refusals; the diagnosis scripts."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import pytest
import torch
from conftest import REPO, compose_train

from study.grid import StudyCell, curve_file, grid, main, run_curves, run_study

# The study's rows as train.py overrides, as the grid ran them before they became configs/row/ files: each row
# file must train exactly this (same config hash), with this label.
OLD_ROWS = {
    "dp_none": ("policy=dp", "preprocess=none"),
    "dp_argus": ("policy=dp", "preprocess=argus"),
    "dp_kyc": ("policy=dp", "preprocess=kyc"),
    "dp_kyc_absolute": ("policy=dp", "preprocess=kyc", "policy.action_mode=absolute"),
    "dp_kyc_zero_stem": ("policy=dp", "preprocess=kyc", "policy.stem_init=zero_extra"),  # new in issue 23: no old runs
    "dp_kyc_zero_stem_absolute": ("policy=dp", "preprocess=kyc", "policy.stem_init=zero_extra", "policy.action_mode=absolute"),
    "dp_argus_erase": ("policy=dp", "preprocess=argus", "policy.augment_erase=0.5"),  # new in issue 23
    "dp_argus_robust": ("policy=dp", "preprocess=argus", "precompute_views=false",  # new: the faults as augmentation
                        "preprocess._target_=policies.robust.RobustArgusPreprocess",
                        "+preprocess.augment={p_extrinsic:0.5,extrinsic:[{translation_cm:0.5,rotation_deg:0.5},"
                        "{translation_cm:1.0,rotation_deg:1.0},{translation_cm:2.0,rotation_deg:2.0}],p_depth:0.5,"
                        "depth:[{noise:1,holes:0.01},{noise:2,holes:0.02},{noise:4,holes:0.05}],sensor:{}}"),
    "dp_argus_obs2": ("policy=dp", "preprocess=argus", "policy.n_obs_steps=2"),  # new in issue 23
    "dp_argus_fill": ("policy=dp", "preprocess=argus", "+preprocess.layer.fill_gaps=true", "+preprocess.layer.max_radius=2.0"),
    "dp_argus_crop": ("policy=dp", "preprocess=argus", "dataset.canonical.crop_ratio=0.9"),  # issue 22: Meta-World's old recipe
    "dp_kyc_faithful": ("policy=dp", "preprocess=kyc", "preprocess.shared_encoder=true", "policy.crop_mode=resized"),  # issue 23
    "dp_kyc_ray_scaled": ("policy=dp", "preprocess=kyc", "preprocess.shared_encoder=true", "policy.crop_mode=resized",  # issue 23
                          "preprocess.ray_scale=0.1"),
    "dp_kyc_absolute_ray_scaled": ("policy=dp", "preprocess=kyc", "policy.action_mode=absolute", "preprocess.ray_scale=0.1"),
    "dp_vista_depth": ("policy=dp", "preprocess=vista_depth"),
    "dp_rgbd": ("policy=dp", "preprocess=rgbd", "policy.stem_init=mean_extra"),  # the depth-matched controls: no old runs
    "dp3": ("policy=dp", "preprocess=cloud"),
    "dp_argus_features": ("policy=dp", "preprocess=argus", "preprocess.features=8"),
    "dp_argus_learned_camera": ("policy=dp", "preprocess=argus", "canonical.learnable=true"),
    "dp_argus_vggt": ("policy=dp", "preprocess=argus", "reconstruction=vggt", "reconstruction.weights=checkpoints/vggt_bench",
                      "reconstruction.image_width=null"),
    "dp_argus_vggt_calib": ("policy=dp", "preprocess=argus", "reconstruction=vggt",  # issue 24
                            "reconstruction.weights=checkpoints/vggt_bench_calib", "reconstruction.image_width=null"),
    "dp_argus_vggt_calib_mixed": ("policy=dp", "preprocess=argus", "reconstruction=vggt",  # issue 24: band + region pairs
                                  "reconstruction.weights=checkpoints/vggt_bench_calib_mixed", "reconstruction.image_width=null"),
    "dda_none": ("policy=dda", "preprocess=none"),
    "dda_argus": ("policy=dda", "preprocess=argus"),
    "dda_argus_vggt_calib_mixed": ("policy=dda", "preprocess=argus", "reconstruction=vggt",  # issue 24: 3DDA from RGB
                                   "reconstruction.weights=checkpoints/vggt_bench_calib_mixed", "reconstruction.image_width=null"),
}


def test_grid_order_and_bad_names():
    cells = grid(["pick_place"], ["fixed", "diverse"], ["dp_none", "dp_argus"], [0, 1])
    assert len(cells) == 8 and cells[0] == StudyCell("pick_place", "fixed", "dp_none", 0)
    assert {c.seed for c in cells[:4]} == {0}  # seed-major: a partial study is a complete table
    with pytest.raises(ValueError, match="methods must be among the study rows"):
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


def test_metaworld_cells_file_under_their_benchmark_and_train_its_recipe(capsys):
    cells = grid(["pick-place-v3", "push-v3"], ["fixed"], ["dp_argus"], [0], benchmark="metaworld")
    cmd = cells[0].command("cpu", "runs", "results")
    assert cells[0].benchmark == "metaworld" and "experiment=cpu_metaworld" in cmd and "dataset.task=pick-place-v3" in cmd
    assert "final_eval.results_file=results/metaworld/pick-place-v3/fixed/dp_argus/seed0.json" in cmd
    assert "hydra.run.dir=runs/metaworld/pick-place-v3/fixed/dp_argus/seed0" in cmd
    assert "final_eval.lock=runs/final_eval.lock" in cmd  # the study's cells evaluate one at a time
    assert cells[1].results_file("results").as_posix() == "results/metaworld/push-v3/fixed/dp_argus/seed0.json"
    with pytest.raises(ValueError, match=r"tasks must be among .*\(benchmark=metaworld\)"):
        grid(["pick_place"], ["fixed"], ["dp_argus"], [0], benchmark="metaworld")
    with pytest.raises(ValueError, match="benchmark must be one of"):
        grid(["pick_place"], ["fixed"], ["dp_argus"], [0], benchmark="robosuite")
    # benchmark=metaworld alone: the five study tasks, both regimes; a DDA row has no Meta-World recipe
    assert main(["benchmark=metaworld", "methods=dp_none", "results_dir=/nonexistent", "dry_run=true"]) == 0
    out = capsys.readouterr().out
    assert out.count("experiment=cpu_metaworld") == 10 and "dataset.task=shelf-place-v3" in out
    assert main(["benchmark=metaworld", "tasks=push-v3", "methods=dda_argus", "results_dir=/nonexistent", "runs_dir=/nonexistent"]) == 2
    assert "missing ['cpu_metaworld_dda']" in capsys.readouterr().err


def test_study_cell_runs_skips_and_resumes(bench_dataset_root, tmp_path):
    results, runs = tmp_path / "results", tmp_path / "runs"
    extra = ["dataset=tabletop", f"dataset.root={bench_dataset_root}", "env=tabletop", "steps=2", "save_freq=1", "keep_freq=2",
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
    assert set(point["successes"]) == {"fixed", "a", "b", "c", "d", "e"}  # a fixed-regime cell: its own cameras too
    assert not run_curves(cells, runs, results, episodes_per_region=1)["done"]  # evaluated once
    # a cheap point (training cameras only) is completed later by the full curve, keeping what it had
    curve_file(results, cells[0], 2).unlink()
    assert not run_curves(cells, runs, results, episodes_per_region=1, steps=[3])["done"]  # no such checkpoint
    assert len(run_curves(cells, runs, results, episodes_per_region=1, regions=["fixed"])["done"]) == 1
    assert set(json.loads(curve_file(results, cells[0], 2).read_text())["successes"]) == {"fixed"}
    assert not run_curves(cells, runs, results, episodes_per_region=1, regions=["fixed"])["done"]
    assert len(run_curves(cells, runs, results, episodes_per_region=1)["done"]) == 1
    assert set(json.loads(curve_file(results, cells[0], 2).read_text())["successes"]) == {"fixed", "a", "b", "c", "d", "e"}
    with pytest.raises(ValueError, match=r"regions must be among .* got \['top'\]"):
        run_curves(cells, runs, results, regions=["top"])
    assert main(["regions=fixed"]) == 2  # the study itself takes no regions=


def test_demos_cells_take_the_experiments_root_and_stale_roots_are_refused(tmp_path):
    from omegaconf import OmegaConf

    from runner.datasets import check_generated

    ov = StudyCell("pick_place", "fixed", "dp_argus", 0, demos=25).dataset_overrides("cpu")
    assert ov == ["dataset.generate.episodes=25", "dataset.generate_missing=true",
                  "dataset.root=data/tabletop_pick_place_fixed_cpu64_25demos"]
    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "argus_bench.json").write_text(json.dumps({"config": {"task": "pick_place", "regime": "fixed", "episodes": 400,
                                                                          "seed": 0, "image_size": 64}}))
    dcfg = OmegaConf.create({"task": "pick_place", "regime": "fixed", "generate": {"kind": "tabletop", "episodes": 400, "image_size": 64}})
    check_generated(dcfg, root)  # the same generation: fine
    dcfg.generate.episodes = 25
    with pytest.raises(ValueError, match="generated with episodes=400; the config asks for episodes=25; to train on it as "
                                         "it is, pass dataset.generate.episodes=400"):
        check_generated(dcfg, root)


def test_dda_cells_train_with_the_dda_recipe_on_the_same_data():
    """dda_* methods run ``experiment=<experiment>_dda`` (cpu_dda), on the dataset the DP cells of that regime use."""
    from study.grid import experiment_dataset_root

    cell = StudyCell("pick_place", "diverse", "dda_argus", 0)
    cmd = cell.command("cpu", "outputs/study", "results")
    assert "experiment=cpu_dda" in cmd and "row=dda_argus" in cmd and "method=dda_argus" in cmd
    assert not any(a.startswith(("policy=", "preprocess=")) for a in cmd)  # the row file selects them
    assert StudyCell("pick_place", "diverse", "dp_argus", 0).experiment("cpu") == "cpu"
    assert experiment_dataset_root("cpu_dda", "pick_place", "diverse") == experiment_dataset_root("cpu", "pick_place", "diverse")
    assert StudyCell("pick_place", "diverse", "dda_none", 0, demos=25).dataset_overrides("cpu")[2] == \
        "dataset.root=data/tabletop_pick_place_diverse_cpu64_25demos"


def test_every_row_file_composes_into_the_training_it_names():
    """configs/row/<name>.yaml under train.py's config (Hydra compose): the head and preprocessing it selects, its
    method name and label; the same config hash as the row's old overrides (the row: block is not training)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf, open_dict

    from runner.checkpoint import config_hash
    from study import rows as study_rows

    rows = study_rows.rows()
    assert set(rows) == set(OLD_ROWS)
    assert [r.order for r in rows.values()] == sorted(r.order for r in rows.values())  # table order
    assert study_rows.default_methods() == ("dp_argus", "dp_none", "dp_kyc_absolute_ray_scaled", "dp_vista_depth")
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        plain = compose("train", overrides=["experiment=cpu"])
        assert "row" not in plain and plain.method is None  # train.yaml composes without a row, as before
        for name, row in rows.items():
            exp = f"experiment={row.experiment('cpu')}"
            cfg = compose("train", overrides=[exp, f"row={name}"], return_hydra_config=True)
            old = compose("train", overrides=[exp, *OLD_ROWS[name], f"method={name}"])
            assert cfg.method == name and cfg.row.label == row.label and row.label
            choices = cfg.hydra.runtime.choices
            assert (f"policy={choices.policy}", f"preprocess={choices.preprocess}") == OLD_ROWS[name][:2] and row.head == choices.policy
            assert row.experiment("cpu") == ("cpu" if row.head == "dp" else "cpu_dda")
            with open_dict(cfg):
                del cfg["hydra"]
            assert config_hash(OmegaConf.to_container(cfg)) == config_hash(OmegaConf.to_container(old)), name
        kyc = compose("train", overrides=["experiment=cpu", "row=dp_kyc_absolute", "preprocess=none"], return_hydra_config=True)
    assert kyc.hydra.runtime.choices.preprocess == "none" and kyc.policy.action_mode == "absolute"  # the command line still wins


def test_a_row_file_without_its_block_or_name_is_refused(tmp_path):
    from study.rows import load_rows

    (tmp_path / "dp_x.yaml").write_text("method: dp_y\nrow: {label: X, order: 1, head: dp}\n")
    with pytest.raises(ValueError, match="dp_x.yaml: a study row must set method: dp_x"):
        load_rows(tmp_path)
    (tmp_path / "dp_x.yaml").write_text("method: dp_x\nrow: {label: X, head: dp}\n")
    with pytest.raises(ValueError, match=r"missing \['order'\]"):
        load_rows(tmp_path)
    (tmp_path / "dp_x.yaml").write_text("method: dp_x\nrow: {label: X, order: 2, head: dda}\n")
    (tmp_path / "dp_w.yaml").write_text("method: dp_w\nrow: {label: W, order: 1, head: dp, default: true}\n")
    rows = load_rows(tmp_path)
    assert list(rows) == ["dp_w", "dp_x"] and rows["dp_x"].experiment("smoke") == "smoke_dda" and rows["dp_w"].default


BAD_VALUES = {"run": ["seeds=x"], "faults": ["levels=x"], "report": ["study", "results_dir=/nonexistent/results"],
              "offline": ["checkpoint=x.pt", "root=y", "frames=many"], "reconstruction": ["layouts=many"],
              "figures": ["task=fly"], "stem-probe": ["frames=0"], "mw-views": ["layouts=0"],
              "grasp-probe": ["expert=true", "task=fly"], "position-probe": ["method=dp_argus", "task=fly"],
              "search": ["stage=size"]}


@pytest.mark.parametrize("tool", sorted(BAD_VALUES))
def test_each_tool_refuses_a_bad_argument_with_one_line(tool, capsys):
    """``python -m study <tool>``: an unknown key, a missing '=', a bad value -> exit 2, one ``error:`` line."""
    from study.__main__ import TOOLS, main as study_main

    assert set(BAD_VALUES) == set(TOOLS)
    for args, says in ((["colour=red"], "unknown option 'colour'"), (["noequals"], "key=value"), (BAD_VALUES[tool], None)):
        assert study_main([tool, *args]) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, (args, err)
        assert says is None or says in err
    assert study_main(["help", tool]) == 0 and "python -m study" in capsys.readouterr().out


def test_python_m_study_lists_the_tools_and_the_module_spellings_still_run(monkeypatch, capsys):
    import runpy

    from study.__main__ import TOOLS, main as study_main

    listed = subprocess.run([sys.executable, "-m", "study"], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert listed.returncode == 0 and [ln.split()[0] for ln in listed.stdout.splitlines()[2:]] == list(TOOLS)
    assert study_main(["nope"]) == 2
    assert capsys.readouterr().err == "error: tool must be one of run, search, faults, report, offline, reconstruction, figures, stem-probe, mw-views, " \
        "grasp-probe, position-probe; " \
        "got 'nope' (python -m study lists them)\n"
    monkeypatch.setattr(sys, "argv", ["study.report", "colour=red"])  # python -m study.report colour=red: a thin alias
    with pytest.raises(SystemExit) as e:
        runpy.run_module("study.report", run_name="__main__")
    assert e.value.code == 2 and "expected one of out, protocol, readme, results_dir" in capsys.readouterr().err


def test_readme_block_keeps_its_marker_and_refuses_a_file_without_one(tmp_path):
    from study.report.readme import rewrite_block

    f = tmp_path / "README.md"
    f.write_text("a\n<!-- study:start (python -m study.report study) -->\nold\n<!-- study:end -->\nb\n")
    rewrite_block(f, "| new |")
    assert f.read_text() == "a\n<!-- study:start (python -m study.report study) -->\n| new |\n<!-- study:end -->\nb\n"
    f.write_text("no markers\n")
    with pytest.raises(ValueError, match="must hold the markers"):
        rewrite_block(f, "x")


def test_the_diagnosis_scripts_agree_on_their_paths():
    """retrain_and_score.sh writes the run stem_probe reads by default, and the result files committed beside
    the diagnosis README (the probe's own output only where the script names it: by default it writes nothing);
    the READMEs name the scripts where they are."""
    from study.diagnosis.stem_probe import ARGS

    sh = (REPO / "study" / "diagnosis" / "retrain_and_score.sh").read_text()
    run_dir = re.search(r"^R=(\S+)$", sh, re.M).group(1)
    results = re.search(r"^D=(\S+)$", sh, re.M).group(1)
    assert ARGS["checkpoint"] == f"{run_dir.replace('$row', 'dp_kyc_absolute')}/checkpoints/last.pt"
    assert ARGS["out"] == "" and "out=$D/stem_probe.txt" in sh and (REPO / results / "stem_probe.txt").is_file()
    written = set(re.findall(r"\$D/(\$\{row\}_\S+?\.json)", sh))
    names = {w.replace("${row}", row).replace("$starts", st) for w in written for row in ("dp_none", "dp_kyc_absolute")
             for st in ("true", "false")}
    assert len(names) == 2 * 6 and all((REPO / results / n).is_file() for n in names), sorted(names)
    for readme in (REPO / "results" / "diagnosis").glob("*/README.md"):
        text = readme.read_text()
        assert "python -m study.grid" not in text and "python -m study.offline" not in text, readme
        assert "results/diagnosis/kyc_fixed/retrain_and_score.sh" not in text, readme


def test_stem_probe_splits_a_kyc_stem(bench_dataset_root, tmp_path, one_thread):
    """A KYC head trained one step through ``row=dp_kyc_absolute``: in the fixed regime its rays are the same in
    every frame, so their part of the stem response does not vary across frames; the RGB part does."""
    from runner.closed_loop import load_policy
    from runner.train_loop import train
    from study.diagnosis.stem_probe import main as probe_main, stem_probe

    out = train(compose_train(["experiment=smoke", "row=dp_kyc_absolute", "dataset=tabletop", f"dataset.root={bench_dataset_root}",
                               "steps=1", "progress=false", f"output_dir={tmp_path}"]))
    policy, _ = load_policy(out["checkpoint"])
    assert policy.config.action_mode == "absolute"
    lines = stem_probe(policy, bench_dataset_root, frames=8)
    assert len(lines) == 2 and lines[0].startswith("camera 0: |W_rgb| ")
    ray = [float(x) for x in re.findall(r"across-frame var rgb \S+ ray (\S+)$", "\n".join(lines), re.M)]
    rgb = [float(x) for x in re.findall(r"across-frame var rgb (\S+) ray", "\n".join(lines))]
    assert ray == [0.0, 0.0] and min(rgb) > 0
    dest = tmp_path / "probe.txt"
    assert probe_main([f"checkpoint={out['checkpoint']}", f"root={bench_dataset_root}", "frames=8", f"out={dest}"]) == 0
    assert dest.read_text().splitlines()[0].split(";")[0] == lines[0].split(";")[0]
    # then where the spatial-softmax keypoints go, with and without the rays
    kp = dest.read_text().splitlines()[2:]
    assert len(kp) == 2 and all(re.fullmatch(r"camera \d: keypoint spread [\d.]+; rays zeroed: spread [\d.]+, keypoints moved [\d.]+", k)
                                for k in kp), kp


def test_keypoint_probe_zeroes_only_kyc_rays(bench_dataset_root, tmp_path, one_thread):
    """An ARGUS head with the coverage mask beside RGB has 4 channels, none of them rays: the keypoint probe
    reports their spread and does not zero the extra channel as if it were KYC's rays."""
    from runner.closed_loop import load_policy
    from runner.train_loop import train
    from study.diagnosis.stem_probe import keypoint_probe
    from torch import nn

    out = train(compose_train(["experiment=smoke", "policy=dp", "preprocess=argus", "preprocess.append_mask=true", "dataset=tabletop",
                               f"dataset.root={bench_dataset_root}", "steps=1", "progress=false", f"output_dir={tmp_path}"]))
    policy, _ = load_policy(out["checkpoint"])
    enc = policy.model.rgb_encoder
    assert (enc[0] if isinstance(enc, nn.ModuleList) else enc).backbone[0].in_channels == 4
    lines = keypoint_probe(policy, bench_dataset_root, frames=4)
    assert len(lines) == 1 and re.fullmatch(r"camera 0: keypoint spread [\d.]+", lines[0]), lines


def test_metaworld_views_holes_near_counts_uncovered_pixels(tmp_path):
    """An 8 x 8 coverage mask with its left half empty: within 1 px of (4, 4) lie the four centres around it, two of
    them uncovered; around (1, 1) all four are, around (7, 7) none; a point with no pixel in reach reads 0. The
    per-episode mode refuses a cell file that is not there or is on another task, an unknown region and a radius of
    0, by name."""
    import torch

    from study.diagnosis.metaworld_views import holes_near, parse_args

    mask = torch.ones(8, 8, dtype=torch.bool)
    mask[:, :4] = False
    uv = torch.tensor([[4.0, 4.0], [1.0, 1.0], [7.0, 7.0], [100.0, 100.0]], dtype=torch.float64)
    assert holes_near(mask, uv, 1.0).tolist() == [0.5, 1.0, 0.0, 0.0]
    assert holes_near(mask, uv[:1], 8.0).item() == pytest.approx(0.5, abs=0.05)  # a wide disc: about half of it
    cell = tmp_path / "seed0.json"
    cell.write_text("{}")
    a = parse_args([f"cells={cell}", "radius=3"])
    assert a["cells"] == [str(cell)] and a["radius"] == 3.0 and a["region"] == "fixed"
    with pytest.raises(ValueError, match="cells must be result files"):
        parse_args([f"cells={tmp_path / 'none.json'}"])
    with pytest.raises(ValueError, match="region must be one of"):
        parse_args(["region=z"])
    with pytest.raises(ValueError, match="radius must be > 0"):
        parse_args(["radius=0"])
    from study.diagnosis.metaworld_views import _episodes

    cell.write_text(json.dumps({"task": "push-v3", "episodes": []}))
    with pytest.raises(ValueError, match="cells must be results on task 'pick-place-v3'"):
        _episodes("pick-place-v3", [str(cell)], "fixed", [0], 64, 5.0)


def test_grasp_map_recovers_a_known_affine_map_and_refuses_too_few_points():
    """Hands at ``0.5 x`` the object's displacement plus a 2 cm offset along y: the fit gives A = 0.5 I, b = (0, 0.02)
    and no residual; a head that always goes to one point gives A = 0, b = that point; collinear or two positions
    cannot fix a 2-D map and are refused by name, as are mismatched shapes."""
    import numpy as np

    from study.diagnosis.grasp_probe import fit_grasp_map

    obj = np.array([[0.0, 0.6], [0.05, 0.62], [-0.03, 0.58], [0.02, 0.65], [0.04, 0.57]])
    hand = 0.5 * obj + np.array([0.0, 0.02])
    fit = fit_grasp_map(obj, hand)
    assert np.allclose(fit["A"], 0.5 * np.eye(2)) and np.allclose(fit["b"], [0.0, 0.02]) and fit["residual_rms_cm"] < 1e-9
    still = fit_grasp_map(obj, np.tile([0.01, 0.7], (5, 1)))
    assert np.allclose(still["A"], 0, atol=1e-12) and np.allclose(still["b"], [0.01, 0.7]) and still["n"] == 5
    with pytest.raises(ValueError, match="non-collinear"):
        fit_grasp_map(obj[:2], hand[:2])
    with pytest.raises(ValueError, match="non-collinear"):
        fit_grasp_map(np.c_[obj[:, 0], obj[:, 0]], hand)
    with pytest.raises(ValueError, match=r"must both be \[N, 2\]"):
        fit_grasp_map(obj, hand[:, :1])


def test_grasp_probe_refuses_bad_arguments_by_name():
    from study.diagnosis.grasp_probe import parse_args

    with pytest.raises(ValueError, match="give checkpoint=.* or expert=true"):
        parse_args([])
    with pytest.raises(ValueError, match="give checkpoint=.* or expert=true"):
        parse_args(["checkpoint=x.pt", "expert=true", "task=push-v3"])
    with pytest.raises(ValueError, match="task must be a Meta-World task"):
        parse_args(["expert=true", "task=pick_place"])
    with pytest.raises(ValueError, match="region must be one of"):
        parse_args(["expert=true", "task=push-v3", "region=z"])
    with pytest.raises(ValueError, match="layouts must be"):
        parse_args(["expert=true", "task=push-v3", "layouts=2"])
    with pytest.raises(ValueError, match="starts must be 'eval' or, with checkpoint=, 'train'.*with expert=true"):
        parse_args(["expert=true", "task=push-v3", "starts=train"])
    with pytest.raises(ValueError, match="starts must be"):
        parse_args(["checkpoint=x.pt", "starts=held_out"])


def test_grasp_probe_train_starts_are_the_recorded_demonstrations(tmp_path):
    """``starts=train`` resets to each recorded demonstration's seed under the dataset's regime (as
    ``record_demo`` did), so the first frame it sees is the demonstration's first frame; a dataset without its
    marker, or fewer demonstrations than asked for, is refused by name."""
    import numpy as np

    from argus_bench.generate import parse_args as gen_args
    from argus_bench.metaworld.dataset import generate
    from argus_bench.metaworld.env import MetaWorldEnv
    from study.diagnosis.grasp_probe import eval_starts, train_starts

    root = tmp_path / "ds"
    summary = generate(gen_args(["benchmark=metaworld", "task=pick-place-v3", "regime=fixed", "episodes=2", f"root={root}",
                                 "image_size=32", "seed=3", "workers=0", "progress=false"]))
    starts = train_starts(root, 2)
    assert [s["reset"] for s in starts] == [{"seed": e["seed"], "options": {"cameras": "fixed"}} for e in summary["episodes"]]
    from argus_bench.dataset import load_dataset

    ds, env = load_dataset(root), MetaWorldEnv("pick-place-v3", image_size=32)
    for ep, s in zip(summary["episodes"], starts):
        obs, _ = env.reset(**s["reset"])
        first = ds[int(ds.meta.episodes[ep["episode"]]["dataset_from_index"])]["observation.images.cam0"]
        np.testing.assert_array_equal((first.permute(1, 2, 0) * 255).round().byte().numpy(), obs["observation.images.cam0"])
    env.close()
    assert len({s["reset"]["options"]["object_seed"] for s in eval_starts(0, "a", 3)}) == 3
    with pytest.raises(ValueError, match="at most the dataset's 2 demonstrations"):
        train_starts(root, 3)
    with pytest.raises(ValueError, match="starts=train needs the head's training dataset at .*nowhere"):
        train_starts(tmp_path / "nowhere", 1)


def test_position_probe_refuses_bad_arguments_by_name():
    from study.diagnosis.position_probe import parse_args

    for argv in ([], ["checkpoint=x.pt", "method=dp_argus", "task=push-v3"]):
        with pytest.raises(ValueError, match="give checkpoint=.* or method=.*one of them"):
            parse_args(argv)
    with pytest.raises(ValueError, match="method must be a study row"):
        parse_args(["method=dp_nothing", "task=push-v3"])
    with pytest.raises(ValueError, match="task must be a Meta-World task"):
        parse_args(["method=dp_argus", "task=pick_place"])
    with pytest.raises(ValueError, match="region must be one of"):
        parse_args(["method=dp_argus", "task=push-v3", "region=z"])
    with pytest.raises(ValueError, match="layouts must be"):
        parse_args(["method=dp_argus", "task=push-v3", "layouts=2"])
    with pytest.raises(ValueError, match="fresh=false leaves nothing to probe without checkpoint="):
        parse_args(["method=dp_argus", "task=push-v3", "fresh=false"])
    assert parse_args(["method=dp_argus", "task=push-v3", "steps=5"])["steps"] == 5


class _KeypointEncoder(torch.nn.Module):
    """What the probe uses of LeRobot's DiffusionRgbEncoder, small: ``do_crop``, a random crop in training and
    ``center_crop`` otherwise, a convolution and a spatial softmax (keypoints in crop coordinates)."""

    def __init__(self, crop: int) -> None:
        import kornia.augmentation as KA
        from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax

        super().__init__()
        self.do_crop, self.maybe_random_crop, self.center_crop = True, KA.RandomCrop((crop, crop)), KA.CenterCrop((crop, crop))
        self.conv, self.pool = torch.nn.Conv2d(3, 4, 3, padding=1), SpatialSoftmax((4, crop, crop), num_kp=4)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (self.maybe_random_crop if self.training else self.center_crop)(x)
        return 10.0 * self.pool(20.0 * self.conv(x)).flatten(1)  # a sharp softmax; features of order 1 per pixel


def _blobs(n: int, seed: int):
    """``n`` one-view samples ``[n, 1, 3, 24, 24]``: a Gaussian blob at pixel ``12 + 3 * (x, y)``, and ``x, y [n, 2]``."""
    import numpy as np

    xy = np.random.default_rng(seed).uniform(-1, 1, (n, 2))
    c = 12 + 3 * torch.tensor(xy, dtype=torch.float32)
    u = torch.arange(24.0)
    img = torch.exp(-((u - c[:, :1, None]) ** 2 + (u[:, None] - c[:, 1:, None]) ** 2) / 2.0)
    return img[:, None, None].expand(n, 1, 3, 24, 24), xy


def test_position_probe_reads_a_position_that_a_random_crop_as_large_as_its_spread_halves():
    """A blob whose pixel position is the object's x, y (±3 px) on a blank 24 px image, cropped to 18 px (shifts of
    0-6 px, the noise a random crop adds): trained with the centre crop the encoder reads the position (A = I);
    with the random crop, nothing in the image anchors the blob, and the least-squares read-out shrinks towards
    var_signal / (var_signal + var_shift) = 3 / (3 + 4) ~ 0.43 of the displacement, as the grasp probe's head does."""
    import numpy as np
    from types import SimpleNamespace

    from study.diagnosis.position_probe import train_regressor

    torch.manual_seed(0)
    policy = SimpleNamespace(model=SimpleNamespace(rgb_encoder=_KeypointEncoder(18)))
    train, test = _blobs(256, 0), _blobs(64, 1)
    centre = train_regressor(policy, train, test, 400, "centre")
    shifted = train_regressor(policy, train, test, 400, "random")
    assert np.allclose(centre["test"]["A"], np.eye(2), atol=0.1) and centre["test"]["rms_cm"] < 10, centre["test"]
    assert np.all((0.25 < np.diag(shifted["test"]["A"])) & (np.diag(shifted["test"]["A"]) < 0.6)), shifted["test"]
    assert policy.model.rgb_encoder.maybe_random_crop is not policy.model.rgb_encoder.center_crop  # copies were trained
    with pytest.raises(ValueError, match="crop must be 'random' or 'centre'"):
        train_regressor(policy, train, test, 1, "left")


def test_position_probe_frozen_readout_reads_keypoints_and_not_pooled_features():
    """The frozen read-out of a head's own encoder: an encoder whose features are the blob's keypoint (a spatial
    softmax on the image itself) gives back the position (A = I); one that averages the image away (the same
    features of every sample) gives A = 0, the mean guessed; the keypoints of randomly cropped views, a shrunken map."""
    import numpy as np
    from types import SimpleNamespace

    from study.diagnosis.position_probe import frozen_readout

    keypoints = _KeypointEncoder(24)
    with torch.no_grad():
        keypoints.conv.weight.zero_(), keypoints.conv.bias.zero_()
        keypoints.conv.weight[:, 0, 1, 1] = 1.0  # every channel: the image, so each keypoint is the blob's centre
    pooled = torch.nn.Sequential(torch.nn.AdaptiveAvgPool2d(1), torch.nn.Flatten())
    train, test = _blobs(128, 0), _blobs(32, 1)
    read = frozen_readout(SimpleNamespace(model=SimpleNamespace(rgb_encoder=keypoints)), train, test)
    blind = frozen_readout(SimpleNamespace(model=SimpleNamespace(rgb_encoder=pooled)), train, test)
    assert np.allclose(read["test"]["A"], np.eye(2), atol=0.05) and read["test"]["rms_cm"] < 5, read["test"]
    assert np.allclose(blind["test"]["A"], 0, atol=0.05), blind["test"]
    # the same keypoints through a random 18 px crop (shifts of 0-6 px against the blob's +-3): the read-out shrinks,
    # and the encoder's inference crop is back in place afterwards
    shifted = _KeypointEncoder(18)
    shifted.conv.load_state_dict(keypoints.conv.state_dict())
    policy = SimpleNamespace(model=SimpleNamespace(rgb_encoder=shifted))
    noisy = frozen_readout(policy, train, test, crop="random")
    assert np.all(np.diag(noisy["test"]["A"]) < 0.7) and noisy["crop"] == "random", noisy["test"]
    assert shifted.center_crop is not shifted.maybe_random_crop
    with pytest.raises(ValueError, match="crop must be 'random' or 'centre'"):
        frozen_readout(policy, train, test, crop="left")


def test_grasp_probe_finds_the_expert_grasping_where_the_puck_is():
    """The scripted expert through the probe's closed loop on six pick-place-v3 layouts: it closes on every one,
    within 1.5 cm of the puck in x-y (its own tolerance), lifts every puck, and its grasp follows the puck's
    displacement (A near the identity)."""
    import numpy as np

    from study.diagnosis.grasp_probe import probe

    res = probe({"expert": True, "task": "pick-place-v3", "checkpoint": "", "region": "fixed", "layouts": 6, "seed": 0,
                 "max_steps": 25, "out": "", "use_ema": True, "starts": "eval"})
    assert res["closed"] == 6 and res["lifted"] == 1.0 and res["offset_cm"]["rms"] < 1.5
    assert np.allclose(res["map"]["A"], np.eye(2), atol=0.2), res["map"]
    assert [r["k"] for r in res["rows"]] == list(range(6)) and all(r["grasp_step"] is not None for r in res["rows"])


def test_metaworld_views_visibility_is_a_depth_test():
    """A camera at the origin looking down +z at a wall 1 m away: a point on the wall is seen, one behind it, behind
    the camera or outside the image is not; and the tool refuses bad arguments by name."""
    import torch

    from study.diagnosis.metaworld_views import parse_args, visible

    K, T, depth = torch.tensor([[[50.0, 0, 32], [0, 50.0, 32], [0, 0, 1]]]), torch.eye(4)[None], torch.full((1, 64, 64), 1.0)
    points = torch.tensor([[0.1, 0.0, 1.0], [0.1, 0.0, 1.5], [0.0, 0.0, -1.0], [2.0, 0.0, 1.0]])
    # on the wall; hidden by the wall; behind the camera; outside the image
    assert visible(points, depth, K, T).tolist() == [[True, False, False, False]]
    assert visible(points[:1], torch.zeros(1, 64, 64), K, T).tolist() == [[False]]  # no measurement there
    two = visible(points[:2], torch.stack([depth[0], torch.full((64, 64), 2.0)]), K.expand(2, 3, 3), T.expand(2, 4, 4))
    assert two.tolist() == [[True, False], [True, True]]  # a second camera whose wall is behind both points
    from study.diagnosis.metaworld_views import pixels_per_cm

    # f = 50 px: 0.5 px per cm at depth 1 m, 0.25 at 2 m (off-axis alike: z-depth); 0 behind the camera
    at = torch.tensor([[0.1, 0.0, 1.0], [0.3, -0.2, 2.0], [0.0, 0.0, -1.0]])
    assert torch.allclose(pixels_per_cm(at, K, T), torch.tensor([[0.5, 0.25, 0.0]], dtype=torch.float64))
    from argus.geometry import look_at
    from study.diagnosis.metaworld_views import table_pixels_per_cm

    # along the table plane: a camera 1 m straight above the point resolves every heading at f / z = 0.5 px/cm; one 1 m
    # away at 30 degrees elevation (azimuth 0) gives 0.5 across its view (heading 90) and 0.5 sin 30 = 0.25 along its
    # line of sight (heading 0); two cameras: each heading read in the better one
    target = torch.tensor([0.2, -0.1, 0.0], dtype=torch.float64)
    top = look_at(target + torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), target, torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64))
    side_eye = target + torch.tensor([math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))], dtype=torch.float64)
    side = look_at(side_eye, target, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
    Ks = K.double().expand(2, 3, 3)
    res = table_pixels_per_cm(target[None], Ks, torch.stack([top, side]), directions=4)  # headings 0, 45, 90, 135
    assert torch.allclose(res[0, 0], torch.full((4,), 0.5, dtype=torch.float64), atol=1e-3)
    assert torch.allclose(res[1, 0, [0, 2]], torch.tensor([0.25, 0.5], dtype=torch.float64), atol=1e-3)
    assert float(res[1].min()) == pytest.approx(0.25, abs=1e-3) and float(res.amax(0).min()) == pytest.approx(0.5, abs=1e-3)
    behind = table_pixels_per_cm(torch.tensor([[0.0, 0.0, -1.0]]), K, T)
    assert behind.shape == (1, 1, 180) and bool((behind == 0).all())
    assert parse_args(["steps=40,10,10"])["steps"] == [10, 40]
    assert parse_args([])["fill_gaps"] is False and parse_args(["fill_gaps=true"])["fill_gaps"] is True
    with pytest.raises(ValueError, match="fill_gaps"):
        parse_args(["fill_gaps=maybe"])
    with pytest.raises(ValueError, match="task must be one of"):
        parse_args(["task=fly-v3"])
    with pytest.raises(ValueError, match="steps must"):
        parse_args(["steps=-1"])
