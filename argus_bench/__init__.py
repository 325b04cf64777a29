"""Simulated viewpoint benchmarks for ARGUS, each behind a thin gymnasium env (LeRobot's env layout too).

- :mod:`argus_bench.tabletop`: the project's MuJoCo tabletop (``pick_place``, ``stack``).
- :mod:`argus_bench.metaworld`: Meta-World v3 tasks (``pick-place-v3``, ``peg-insert-side-v3``, ...) with
  the same cameras, regions, observations and datasets.

Shared by the benchmarks: :mod:`argus_bench.evaluate` (the batched closed-loop evaluation over camera
regions), :mod:`argus_bench.generate` (``python -m argus_bench.generate benchmark=... key=value``),
:mod:`argus_bench.render` (headless RGB-D rendering) and :mod:`argus_bench.lerobot_layout` (the
observation layout of LeRobot's rollout).

Importing this package imports no simulator and sets no environment variable; it registers the gym ids
``gym_argus_bench/<task>`` (the id LeRobot's env config builds from its package name and task), whose
entry point imports the simulator on first ``gym.make``.
"""

from __future__ import annotations

GYM_NAMESPACE = "gym_argus_bench"
BENCHMARK_TASKS: dict[str, tuple[str, ...]] = {
    "tabletop": ("pick_place", "stack"),
    # argus_bench.metaworld.tasks.TASKS (tested equal)
    "metaworld": ("pick-place-v3", "peg-insert-side-v3", "shelf-place-v3", "pick-place-wall-v3", "push-v3",
                  "bin-picking-v3", "assembly-v3", "pick-out-of-hole-v3"),
}
"""Every benchmark's task names (kept here so that listing them imports no simulator)."""

def env_id(task: str) -> str:
    """The gym id of a task: ``gym_argus_bench/<task>``."""
    return f"{GYM_NAMESPACE}/{task}"


def benchmark_of(task: str) -> str:
    """The benchmark that has ``task`` (ValueError naming the known tasks otherwise)."""
    for bench, tasks in BENCHMARK_TASKS.items():
        if task in tasks:
            return bench
    known = ", ".join(f"{b}: {', '.join(t)}" for b, t in BENCHMARK_TASKS.items())
    raise ValueError(f"task must be one of the benchmarks' tasks ({known}); got {task!r}")


def make_env(task: str, layout: str = "argus", episode_length: int | None = None, **kwargs):
    """The gym entry point of ``gym_argus_bench/<task>``.

    ``layout="argus"``: the benchmark's own observation dict (the dataset keys); ``"lerobot"``: the same
    env behind :class:`~argus_bench.lerobot_layout.LeRobotLayout` (``pixels``, ``agent_pos``, ...), as
    ``lerobot-eval`` expects. ``episode_length``: the env's step limit (None: the task's; not
    ``max_episode_steps``, which ``gym.make`` would take for a TimeLimit wrapper of its own). Other keyword
    arguments go to the benchmark's env (``depth_unit`` to the LeRobot layout).
    """
    if layout not in ("argus", "lerobot"):
        raise ValueError(f"layout must be 'argus' or 'lerobot'; got {layout!r}")
    bench = benchmark_of(task)
    depth_unit = kwargs.pop("depth_unit", "mm")
    if bench == "tabletop":
        from argus_bench.tabletop.env import TabletopEnv

        env = TabletopEnv(task, max_episode_steps=episode_length, **kwargs)
    elif bench == "metaworld":
        from argus_bench.metaworld.env import MetaWorldEnv

        env = MetaWorldEnv(task, max_episode_steps=episode_length, **kwargs)
    if layout == "argus":
        return env
    from argus_bench.lerobot_layout import LeRobotLayout

    return LeRobotLayout(env, depth_unit=depth_unit)


def register_envs() -> None:
    """Register ``gym_argus_bench/<task>`` for every task of every benchmark (idempotent, imports no simulator)."""
    import gymnasium as gym

    for tasks in BENCHMARK_TASKS.values():
        for task in tasks:
            if env_id(task) not in gym.registry:
                gym.register(id=env_id(task), entry_point="argus_bench:make_env", kwargs={"task": task})


try:  # gymnasium is in the [bench] extra; without it the ids are simply not registered
    register_envs()
except ImportError:  # pragma: no cover
    pass
