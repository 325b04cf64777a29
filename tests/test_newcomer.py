"""What a new user met on a fresh clone, each fixed: the commands as the README writes them, and one clear line for
each bad input (issue "Heads apart from the machinery", "What a new user met")."""

from __future__ import annotations

import functools
import json
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import compose_train

REPO = Path(__file__).resolve().parents[1]


def test_lerobot_layout_hands_the_task_as_a_string_across_processes():
    """LeRobot's rollout reads ``get_attr("task")`` from async workers: it must pickle (the simulator's task held
    MuJoCo state and killed the worker), and it is the instruction."""
    import gymnasium as gym

    from argus_bench import make_env

    env = make_env("pick_place", layout="lerobot", image_size=16)
    try:
        assert isinstance(env.task, str) and env.task == env.task_description and pickle.loads(pickle.dumps(env.task))
    finally:
        env.close()
    # spawn, not fork: a forked worker of this multi-threaded process can deadlock (LeRobot's own workers start clean)
    vec = gym.vector.AsyncVectorEnv([functools.partial(make_env, "pick_place", layout="lerobot", image_size=16)],
                                    context="spawn")
    try:
        vec.reset(seed=0)
        assert vec.get_attr("task") == (env.task,)
    finally:
        vec.close()


def test_the_design_card_command_trains_on_the_tabletop():
    """``python train.py policy=dp preprocess=argus`` composes the tabletop benchmark (its own root, generated on first
    use) and its env, not a synthetic scene."""
    cfg = compose_train(["policy=dp", "preprocess=argus"])
    assert cfg.dataset.generate.kind == "tabletop" and cfg.env.task == "pick_place"
    assert cfg.dataset.root == cfg.dataset.default_root and not cfg.allow_slow


def test_lerobot_train_with_a_missing_root_says_so_in_one_line(tmp_path):
    from lerobot_policy_argus import check_dataset_root

    missing = tmp_path / "typo"
    msg = check_dataset_root(["/usr/bin/lerobot-train", "--policy.type=argus_dp", f"--dataset.root={missing}"])
    assert msg.startswith(f"--dataset.root must be a LeRobot dataset; got '{missing}'") and "argus_bench.generate" in msg
    assert check_dataset_root(["/usr/bin/lerobot-eval", f"--dataset.root={missing}"]) is None  # only lerobot-train
    r = subprocess.run([sys.executable, "-c", "import sys; sys.argv = ['lerobot-train', '--dataset.root=" + str(missing) + "']; "
                        "import lerobot_policy_argus"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and r.stderr.startswith("error: --dataset.root"), r.stderr


def test_an_empty_policy_config_names_its_file(tmp_path):
    from runner.closed_loop import check_config_json

    (tmp_path / "config.json").write_text("")
    with pytest.raises(ValueError, match=rf"policy config {tmp_path / 'config.json'} is not valid JSON"):
        check_config_json(tmp_path / "config.json")
    (tmp_path / "config.json").write_text(json.dumps({"n_obs_steps": 1}))
    with pytest.raises(ValueError, match="must be a JSON object with the policy's 'type'"):
        check_config_json(tmp_path / "config.json")


def test_an_error_is_printed_once(tmp_path):
    """train.py on a root that does not exist: one ``error:`` line, naming the path and the command that makes it."""
    missing = tmp_path / "nope"
    r = subprocess.run([sys.executable, "train.py", "experiment=cpu", f"dataset.root={missing}", f"hydra.run.dir={tmp_path / 'run'}"],
                       capture_output=True, text=True, cwd=REPO, timeout=300)
    out = r.stdout + r.stderr
    errors = [x for x in out.splitlines() if str(missing) in x]
    assert r.returncode == 2 and len(errors) == 1, out[-2000:]
    line = errors[0]
    assert line.startswith("error: dataset.root must be a LeRobot dataset") and "python -m argus_bench.generate" in line
    assert [x for x in (tmp_path / "run" / "train.log").read_text().splitlines() if str(missing) in x] != []  # and in the log


def test_one_image_size_limit_for_every_command():
    from argus_bench.cameras import MIN_IMAGE_PX
    from argus_bench.env import image_hw
    from argus_bench.generate import BENCHMARKS
    from lerobot_policy_argus import ArgusBenchEnvConfig

    msgs = []
    for check in (lambda: image_hw(MIN_IMAGE_PX - 1),
                  lambda: BENCHMARKS["tabletop"]().config(task="pick_place", regime="fixed", episodes=1, root="x",
                                                          image_size=MIN_IMAGE_PX - 1).validate(),
                  lambda: ArgusBenchEnvConfig(image_size=MIN_IMAGE_PX - 1)):
        with pytest.raises(ValueError) as e:
            check()
        msgs.append(str(e.value))
    assert all(f"{MIN_IMAGE_PX}" in m for m in msgs), msgs
    assert image_hw(MIN_IMAGE_PX) == (MIN_IMAGE_PX, MIN_IMAGE_PX)


def test_the_readme_is_short_and_self_contained():
    text = (REPO / "README.md").read_text()
    lines = text.splitlines()
    assert len(lines) < 300, len(lines)
    assert "../shared" not in text  # a clone has no ../shared: conventions live in CONTRIBUTING.md
    assert "make demo" in text and "make test" in text
    first_map = next(i for i, x in enumerate(lines) if "argus_bench/" in x and "runner/" not in x or "runner/" in x)
    assert first_map < 100, "the layout map sits near the top"
    assert (REPO / "CONTRIBUTING.md").is_file() and "T_world_cam" in (REPO / "CONTRIBUTING.md").read_text()
