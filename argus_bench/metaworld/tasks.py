"""Meta-World v3 tasks of the benchmark: instructions, episode caps, seeded layouts, working boxes, experts.

A layout is Meta-World's own randomisation (object and goal positions) drawn from a seed: ``MT1(task)``,
``set_task(train_tasks[0])``, then ``_freeze_rand_vec = False; seeded_rand_vec = True`` and
``env.seed(s); env.reset()`` (Meta-World ignores ``reset(seed=)``). MT1, not ML1: ML1 hides the goal
from the state the scripted experts read.

The expert is Meta-World's scripted policy (``metaworld.policies``), privileged (it reads the object and
goal positions from Meta-World's state vector). It answers at Meta-World's rate with a hand velocity;
:class:`MetaWorldExpert` holds that velocity over one control period and hands out the absolute target it
reaches, i.e. the benchmark's action (see :mod:`argus_bench.metaworld.env`). With one Meta-World step per
action this is Meta-World's own expert exactly.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np

TASK_INSTRUCTIONS = {
    "pick-place-v3": "pick up the puck and place it at the goal",
    "peg-insert-side-v3": "pick up the peg and insert it sideways into the hole",
    "shelf-place-v3": "pick up the puck and place it on the shelf",
    "pick-place-wall-v3": "pick up the puck, lift it over the wall and place it at the goal",
    "push-v3": "push the puck to the goal",
    "bin-picking-v3": "pick up the puck from one bin and place it in the other bin",
    "assembly-v3": "pick up the nut and place it onto the peg",
    "pick-out-of-hole-v3": "pick the puck out of the hole and bring it to the goal",
}
TASKS = tuple(TASK_INSTRUCTIONS)
"""The Meta-World tasks the benchmark registers (gym ids ``gym_argus_bench/<task>``)."""

MAX_EPISODE_STEPS = {
    "pick-place-v3": 60,
    "peg-insert-side-v3": 240,
    "shelf-place-v3": 150,
    "pick-place-wall-v3": 120,
    "push-v3": 80,
    "bin-picking-v3": 220,
    "assembly-v3": 100,
    "pick-out-of-hole-v3": 250,
}
"""Episode cap per task, in control steps (40 Hz): twice the expert's 95th-percentile successful length over
layouts 0-99, rounded up to 10. The expert then succeeded on 100/100 layouts of every task but
peg-insert-side (90) and shelf-place (88), 27 (pick-place) to 96 (pick-out-of-hole) steps on average.
Meta-World's own limit (500 steps at 80 Hz) lets a failing policy run 2-8 times longer; the cap keeps a
50-episode evaluation affordable. Demonstrations longer than the cap count as expert failures."""

BOX_MARGIN = 0.04
"""Margin (m) of :func:`working_box` around the positions it samples, in x and y and above."""


@functools.lru_cache(maxsize=None)
def _benchmark(task: str):
    import metaworld

    return metaworld.MT1(task, seed=0)  # 1-2 s: built once per task and process


def make_raw_env(task: str):
    """A Meta-World v3 env of ``task`` in seeded-layout mode (``env.seed(s); env.reset()`` -> layout ``s``)."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {list(TASKS)}; got {task!r}")
    mt = _benchmark(task)
    env = mt.train_classes[task]()
    env.set_task(mt.train_tasks[0])
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    env.max_path_length = 2**62  # MetaWorldEnv truncates at its own cap
    return env


def layout_points(env, seed: int) -> np.ndarray:
    """Object(s), goal and tool-centre positions ``[N, 3]`` (world, m) of the layout ``seed`` of a raw env."""
    env.seed(int(seed))
    env.reset()
    objs = np.asarray(env._get_pos_objects(), float).reshape(-1, 3)
    return np.concatenate([objs, np.asarray(env._target_pos, float)[None], np.asarray(env.tcp_center, float)[None]])


def working_box(task: str, samples: int = 32, margin: float = BOX_MARGIN) -> list[list[float]]:
    """The task's working volume ``[[x0, y0, z0], [x1, y1, z1]]`` (world, m), taken from the benchmark.

    The bounding box of the object, goal and hand start positions over ``samples`` seeded layouts
    (seeds 0 .. samples - 1), grown by ``margin`` in x, y and above, down to the table top (z = 0) and
    rounded outwards to 1 cm. The canonical camera frames it (``canonical=fit``) and the cameras look at
    its centre: one rule for every task, nothing set by hand per task.
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1; got {samples}")
    env = make_raw_env(task)
    pts = np.concatenate([layout_points(env, s) for s in range(samples)])
    env.close()
    lo, hi = pts.min(0) - margin, pts.max(0) + margin
    lo, hi = np.floor(lo * 100 - 1e-6) / 100, np.ceil(hi * 100 + 1e-6) / 100
    lo[2] = 0.0
    return [[round(float(v), 2) for v in lo], [round(float(v), 2) for v in hi]]


WORKING_BOXES: dict[str, list[list[float]]] = {
    "pick-place-v3": [[-0.14, 0.56, 0.0], [0.14, 0.94, 0.34]],
    "peg-insert-side-v3": [[-0.36, 0.36, 0.0], [0.27, 0.74, 0.2]],
    "shelf-place-v3": [[-0.14, 0.46, 0.0], [0.14, 0.94, 0.35]],
    "pick-place-wall-v3": [[-0.09, 0.56, 0.0], [0.09, 0.94, 0.34]],
    "push-v3": [[-0.14, 0.56, 0.0], [0.14, 0.94, 0.2]],
    "bin-picking-v3": [[-0.25, 0.56, 0.0], [0.17, 0.79, 0.2]],
    "assembly-v3": [[-0.14, 0.55, 0.0], [0.17, 0.89, 0.2]],
    "pick-out-of-hole-v3": [[-0.14, 0.46, 0.0], [0.14, 0.8, 0.34]],
}
""":func:`working_box` of every task (tested equal), so that reading it needs no simulation."""


def workspace_box(task: str) -> list[list[float]]:
    """The points ARGUS keeps (``dataset.workspace``): the working box + 8 cm around, 2 cm below the table, 10 cm above."""
    lo, hi = (np.asarray(v, float) for v in WORKING_BOXES[task])
    lo, hi = lo - [0.08, 0.08, 0.02], hi + [0.08, 0.08, 0.1]
    return [[round(float(v), 2) for v in lo], [round(float(v), 2) for v in hi]]


def box_centre(task: str) -> np.ndarray:
    """Where the benchmark's cameras look: the centre of the task's working box (world, m)."""
    lo, hi = (np.asarray(v, float) for v in WORKING_BOXES[task])
    return (lo + hi) / 2


def box_radius(task: str) -> float:
    """Half the diagonal of the task's working box (m): the cameras' distances scale with it."""
    lo, hi = (np.asarray(v, float) for v in WORKING_BOXES[task])
    return float(np.linalg.norm(hi - lo) / 2)


def expert_policy(task: str):
    """Meta-World's scripted policy of ``task``."""
    from metaworld.policies import ENV_POLICY_MAP

    return ENV_POLICY_MAP[task]()


class MetaWorldExpert:
    """Meta-World's scripted expert at the benchmark's control rate (``act()`` -> the env's action ``[4]``).

    Each call reads the env's latest Meta-World state, asks the scripted policy for its hand velocity
    (Meta-World's action: a displacement of ``action_scale`` m per unit per Meta-World step, clipped to
    [-1, 1]) and returns the absolute hand target that holds it over one control period, with the grab
    effort. ``done``: the task is solved (the env has terminated).
    """

    def __init__(self, env: Any) -> None:  # a MetaWorldEnv (env.py imports this module)
        self.env = env
        self.policy = expert_policy(env.task_name)

    @property
    def done(self) -> bool:
        return bool(self.env.task.is_success())

    def act(self) -> np.ndarray:
        env = self.env
        with warnings.catch_warnings():  # "Constant(s) may be too high": the env clips like Meta-World does
            warnings.simplefilter("ignore", UserWarning)
            a = np.asarray(self.policy.get_action(env.metaworld_state()), np.float64)
        step = np.clip(a[:3], -1.0, 1.0) * env.action_scale * env.substeps
        return np.array([*(env.mocap_pos() + step), np.clip(a[3], -1.0, 1.0)], np.float32)


class MetaWorldTask:
    """The surface :mod:`argus_bench.evaluate` reads from a benchmark's task (``is_success``, ``instruction``)."""

    def __init__(self, env: Any) -> None:  # a MetaWorldEnv (env.py imports this module)
        self.env = env
        self.name = env.task_name
        self.instruction = TASK_INSTRUCTIONS[env.task_name]

    def is_success(self) -> bool:
        """Meta-World's success check of the current state (evaluated by the env at reset and every step)."""
        return bool(self.env._success)

    def expert(self) -> MetaWorldExpert:
        return MetaWorldExpert(self.env)

    def privileged(self) -> dict[str, Any]:
        """True object and goal positions (world, m): what the expert reads."""
        mw = self.env.metaworld_env
        return {"objects": np.asarray(mw._get_pos_objects(), float).reshape(-1, 3).copy(),
                "goal": np.asarray(mw._target_pos, float).copy()}
