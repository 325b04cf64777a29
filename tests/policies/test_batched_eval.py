"""Batched closed-loop evaluation: an episode's actions do not depend on which episodes share its batch.

``argus_bench.evaluate.evaluate_policy`` calls ``policy.reset(seeds=...)`` with one seed per row; every
head must draw all its sampling noise (initial sample and, for DDPM, every step's noise) from that
row's generator. Untrained tiny heads suffice: the check is about noise, not skill.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence

import numpy as np
import pytest
import torch
from conftest import REPO, compose_train

from argus_bench.evaluate import evaluate_policy
from runner.build import build

pytestmark = pytest.mark.usefixtures("one_thread")

HEADS = [("smoke", "none"), ("smoke", "argus"), ("smoke", "kyc"), ("smoke", "none policy.inference_scheduler=DDPM"),
         ("smoke_dda", "none"), ("smoke_dda", "argus")]
"""(experiment, "preprocess [more overrides]"): DP with DDPM draws step noise too, which must also come from the row."""


class Recorder:
    """Wraps a head; keeps every action row it returns, per wave."""

    def __init__(self, policy: torch.nn.Module) -> None:
        self.policy, self.waves = policy, []

    def reset(self, seeds: Sequence[int] | None = None) -> None:
        self.policy.reset(seeds=seeds)
        self.waves.append([])

    def select_action(self, obs):
        a = self.policy.select_action(obs)
        self.waves[-1].append(a.detach().cpu().numpy().copy())
        return a

    def per_episode(self) -> list[np.ndarray]:
        """``[steps, A]`` actions of each episode, in plan order (rows of a wave are consecutive episodes)."""
        return [np.stack([step[i] for step in w]) for w in self.waves for i in range(len(w[0]))]


@pytest.mark.parametrize(("experiment", "preprocess"), HEADS)
def test_batched_and_one_at_a_time_actions_agree(bench_dataset_root, tmp_path, experiment, preprocess):
    cfg = compose_train([f"experiment={experiment}", "dataset=tabletop", f"dataset.root={bench_dataset_root}",
                         *[f"preprocess={preprocess.split()[0]}", *preprocess.split()[1:]], "dataset.canonical.image_size=[32,32]", "policy.n_action_steps=2",
                         "progress=false", f"output_dir={tmp_path}"])
    policy = build(cfg)["policy"].eval()
    assert "seeds" in inspect.signature(policy.reset).parameters, type(policy).__name__
    kw = dict(regions=("a", "d", "e"), episodes_per_region=1, seed=3, image_size=32, max_steps=3, progress=False)
    rec1, rec3 = Recorder(policy), Recorder(policy)
    one = evaluate_policy(rec1, "pick_place", num_envs=1, **kw)
    three = evaluate_policy(rec3, "pick_place", num_envs=3, **kw)
    assert len(rec1.waves) == 3 and len(rec3.waves) == 1
    acts1, acts3 = rec1.per_episode(), rec3.per_episode()
    assert len(acts1) == len(acts3) == 3
    for a, b in zip(acts1, acts3, strict=True):
        assert a.shape == b.shape == (3, 5) and np.isfinite(a).all()
        np.testing.assert_allclose(a, b, atol=1e-5, rtol=0)
    for a, b in zip(one.episodes, three.episodes, strict=True):
        assert (a["region"], a["k"], a["success"], a["steps"]) == (b["region"], b["k"], b["success"], b["steps"])
        np.testing.assert_allclose(a["final_state"], b["final_state"], atol=1e-5)
    # rows do draw different noise (a head that ignored its seeds and shared one sample would be caught above
    # only by chance): two rows with the same seed agree, different seeds disagree
    policy.reset(seeds=[7, 7, 8])
    obs = rec3_obs(bench_dataset_root)
    with torch.no_grad():
        a = policy.select_action(obs).numpy()
    np.testing.assert_allclose(a[0], a[1], atol=1e-6, rtol=0)
    assert not np.allclose(a[0, :3], a[2, :3], atol=1e-6)


def rec3_obs(root) -> dict:
    """Three identical benchmark observations (the first frame of one episode), as the env hands them over."""
    from argus_bench.evaluate import to_policy_observation
    from argus_bench.tabletop.env import TabletopEnv

    env = TabletopEnv("pick_place", image_size=32)
    try:
        first, _ = env.reset(seed=11, options={"cameras": "fixed"})
    finally:
        env.close()
    return to_policy_observation([first] * 3, "pick", "cpu")


def test_final_evaluations_holding_one_lock_take_turns(tmp_path):
    """``final_eval.lock``: a second process blocks while the first holds the file, then proceeds; no lock, no wait."""
    import subprocess
    import sys
    import time

    from runner.closed_loop import exclusive

    lock, marks = tmp_path / "runs" / "final_eval.lock", tmp_path / "marks"
    child = ("import sys, time\nfrom runner.closed_loop import exclusive\n"
             "with exclusive(sys.argv[1]):\n    open(sys.argv[2], 'a').write(f'{time.time()}\\n')\n")
    with exclusive(lock):
        assert lock.is_file()  # made, folder and all
        p = subprocess.Popen([sys.executable, "-c", child, str(lock), str(marks)], cwd=REPO)
        time.sleep(1.5)
        assert not marks.exists() and p.poll() is None  # blocked on the held lock
        released = time.time()
    assert p.wait(timeout=60) == 0
    assert float(marks.read_text()) >= released
    with exclusive(None):
        pass
