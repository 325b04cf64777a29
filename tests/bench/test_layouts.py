"""Layout families of the closed-loop evaluation: the shared family every committed result was scored on is
reproduced exactly, and the protocol's sealed family is new, per region and deterministic."""

from __future__ import annotations

import json

import pytest
from conftest import REPO, compose_train

from argus_bench.dataset import episode_seed
from argus_bench.evaluate import EVAL_CAMERAS, LAYOUTS, SEALED_EPISODES, EvalResult, check_plan, eval_seeds

pytestmark = pytest.mark.usefixtures("one_thread")

CELL = REPO / "results" / "pick_place" / "fixed" / "dp_argus" / "seed0.json"


def test_the_default_family_reproduces_every_committed_episode():
    """The committed cell named in the issue, then every committed cell file: each episode's recorded seeds are
    what eval_seeds' default gives (their eval_seed; the file predates the layouts field: the shared family)."""
    files = [CELL, *sorted((REPO / "results").rglob("seed*.json"))]
    checked = 0
    for f in files:
        d = json.loads(f.read_text())
        if not d.get("episodes") or "successes" not in d:
            continue
        seed = int((d.get("timing") or {}).get("eval_seed") or 0)
        assert EvalResult.from_dict(d).layouts == "shared", f
        for e in d["episodes"]:
            assert eval_seeds(seed, e["region"], e["k"]) == (e["object_seed"], e["camera_seed"]), (f, e["region"], e["k"])
            assert eval_seeds(seed, e["region"], e["k"], layouts="shared") == (e["object_seed"], e["camera_seed"])
            checked += 1
    assert checked >= 60 * 100, checked  # the cell alone has 60; the committed study far more


def test_the_sealed_family_is_new_per_region_and_deterministic():
    K = 50
    sealed = {(r, k): eval_seeds(0, r, k, "sealed") for r in EVAL_CAMERAS for k in range(K)}
    assert sealed == {(r, k): eval_seeds(0, r, k, "sealed") for r in EVAL_CAMERAS for k in range(K)}  # deterministic
    objs = [o for o, _ in sealed.values()]
    assert len(set(objs)) == len(objs)  # per region: no region (nor k) repeats another's layout
    for k in range(K):
        assert len({sealed[r, k][0] for r in EVAL_CAMERAS}) == len(EVAL_CAMERAS)
    old = {s for fam in (0, 1) for r in EVAL_CAMERAS for k in range(K) for s in eval_seeds(fam, r, k)}
    demos = {episode_seed(0, e, a) for e in range(400) for a in range(3)}
    every = {s for pair in sealed.values() for s in pair}
    assert not every & old and not every & demos
    assert len(every) == 2 * len(sealed)  # object and camera streams apart
    assert eval_seeds(1, "a", 0, "sealed") != eval_seeds(0, "a", 0, "sealed")  # seed still picks a family within it
    assert LAYOUTS == ("shared", "sealed") and SEALED_EPISODES == 30


def test_an_unknown_family_is_refused_by_name():
    with pytest.raises(ValueError, match="layouts must be one of"):
        eval_seeds(0, "a", 0, "hidden")
    with pytest.raises(ValueError, match="layouts must be one of"):
        check_plan(["a"], 1, 0, layouts="validation")


def test_a_final_evaluation_scores_and_records_the_family_it_was_given(bench_dataset_root, tmp_path):
    """train.py's final_eval with final_eval.layouts=sealed: the episodes are the sealed family's, the cell file says
    so, and it records the training code's dirty flag; the default stays the shared family."""
    from runner.closed_loop import FinalEval, final_evaluation
    from runner.train_loop import train

    run = tmp_path / "run"
    base = ["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=none", "steps=1",
            "progress=false", f"output_dir={run}", "final_eval.regions=[fixed,b]", "final_eval.episodes_per_region=2", "env=tabletop",
            "env.max_steps=1", "env.videos_per_region=0"]
    cfg = compose_train([*base, "final_eval.layouts=sealed", f"final_eval.results_file={tmp_path / 'sealed.json'}"])
    out = train(cfg)
    final_evaluation(FinalEval.from_config(cfg), out["checkpoint"], run / "eval_final")
    d = json.loads((tmp_path / "sealed.json").read_text())
    assert d["layouts"] == "sealed"
    assert [(e["region"], e["k"], e["object_seed"], e["camera_seed"]) for e in d["episodes"]] == \
        [(r, k, *eval_seeds(0, r, k, "sealed")) for r in ("fixed", "b") for k in range(2)]
    assert isinstance(d["timing"]["dirty"], bool)
    assert d["timing"]["dirty"] == (d["timing"]["commit"] is None or d["timing"]["commit"].endswith("+dirty"))
    cfg = compose_train([*base, f"final_eval.results_file={tmp_path / 'shared.json'}"])
    final_evaluation(FinalEval.from_config(cfg), out["checkpoint"], run / "eval_final2")
    d = json.loads((tmp_path / "shared.json").read_text())
    assert d["layouts"] == "shared"
    assert [(e["object_seed"], e["camera_seed"]) for e in d["episodes"]] == [eval_seeds(0, r, k) for r in ("fixed", "b") for k in range(2)]


def test_eval_configs_default_to_the_shared_family():
    from omegaconf import OmegaConf

    for name in ("tabletop", "metaworld"):
        assert OmegaConf.load(REPO / "configs" / "env" / f"{name}.yaml").layouts == "shared"
    assert OmegaConf.load(REPO / "configs" / "train.yaml").final_eval.layouts == "shared"
