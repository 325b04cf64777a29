"""Results files record no absolute path (issue 21): videos, checkpoint and dataset paths are portable."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from conftest import REPO, compose_train

from argus_bench.evaluate import portable_path

pytestmark = pytest.mark.usefixtures("one_thread")


def strings(x):
    if isinstance(x, str):
        yield x
    elif isinstance(x, dict):
        for v in x.values():
            yield from strings(v)
    elif isinstance(x, list):
        for v in x:
            yield from strings(v)


def test_portable_path_rule(tmp_path):
    assert portable_path(REPO / "outputs" / "study" / "x" / "checkpoints" / "last.pt", tmp_path) == "outputs/study/x/checkpoints/last.pt"
    assert portable_path(tmp_path / "run" / "eval_final" / "videos" / "a.mp4", tmp_path / "run") == "eval_final/videos/a.mp4"
    assert portable_path(tmp_path / "data" / "pp", tmp_path / "runs" / "r1") == "../../data/pp"
    here = Path.cwd()
    try:  # a relative path is read from the working directory
        os.chdir(tmp_path)
        assert portable_path("run/checkpoints/last.pt", tmp_path / "run") == "checkpoints/last.pt"
    finally:
        os.chdir(here)


def test_a_final_evaluation_records_no_absolute_path(bench_dataset_root, tmp_path):
    from runner.closed_loop import FinalEval, final_evaluation
    from runner.train_loop import train

    run = tmp_path / "run"
    cfg = compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=none",
                         "steps=1", "progress=false", f"output_dir={run}", "final_eval.regions=[a]",
                         "final_eval.episodes_per_region=1", "env=tabletop", "env.max_steps=2", f"final_eval.results_file={tmp_path / 'cell.json'}"])
    out = train(cfg)
    final_evaluation(FinalEval.from_config(cfg), out["checkpoint"], run / "eval_final")
    for f in (run / "eval_final" / "results.json", tmp_path / "cell.json"):  # the run's file and the study's cell copy
        res = json.loads(f.read_text())
        absolute = [s for s in strings(res) if os.path.isabs(s) or str(tmp_path) in s or str(REPO) in s]
        assert absolute == [], (f, absolute)
        assert res["videos"] == ["eval_final/videos/pick_place_a_0.mp4"] and (run / res["videos"][0]).is_file()
        assert res["timing"]["checkpoint"] == "checkpoints/last.pt" and (run / res["timing"]["checkpoint"]).is_file()
        root = res["timing"]["train_dataset"]["root"]
        assert (run / root).resolve() == bench_dataset_root.resolve(), root
