"""Meta-World diagnosis: where a head closes its gripper, against where the object is.

    python -m study grasp-probe checkpoint=<run>/checkpoints/last.pt [region=fixed] [layouts=40] [seed=0] \\
        [max_steps=40] [out=FILE]
    python -m study grasp-probe expert=true task=<metaworld task> [same]      (the scripted expert: the reference)

A missed grasp (the gripper closed beside the object) can be a head that reads the object's position from the image
but with an offset, or one that does not read it at all and goes where the object usually lies. The probe tells them
apart without touching the simulator: ``layouts`` evaluation layouts (``argus_bench.evaluate.eval_seeds(seed,
region, k)``, so ``k < 10`` are a cell's own episodes in ``region``) are rolled out together, closed loop, from the
head's own observations, and at the first step its grab effort passes :data:`CLOSING` the hand and the object are
recorded. Over the layouts the object's table position varies (a few centimetres), so a least-squares fit
``hand_xy = A @ object_xy + b`` (:func:`fit_grasp_map`) says how much of the object's displacement the grasp
follows: ``A = I`` for a head that reads it, ``A = 0`` for one that ignores it (then ``b`` is where it always goes).
Also the offset ``hand - object`` (mean and RMS, cm) and whether the object was lifted 2 cm by ``max_steps``.
Writes ``out`` (JSON) when given and prints it.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from argus.cli import parse_kv, run_tool, to_bool, to_int
from argus.io import atomic_write_text

__all__ = ["fit_grasp_map", "grasp_rollouts", "main"]

LIFT_M = 0.02
"""The object counts as lifted when it has risen this much above its start."""
CLOSING = 0.45
"""A grab effort above this closes: Meta-World's experts command 0 (open) and 0.9 (close), the heads learn theirs."""


def fit_grasp_map(obj_xy: np.ndarray, hand_xy: np.ndarray) -> dict[str, Any]:
    """Least squares ``hand_xy [N, 2] ~ obj_xy [N, 2] @ A.T + b`` (metres): ``A [2, 2]`` (how much of the object's
    displacement the hand follows), ``b [2]`` (m) and the residual RMS (cm). ``N >= 3`` with non-collinear objects."""
    obj_xy, hand_xy = np.asarray(obj_xy, np.float64), np.asarray(hand_xy, np.float64)
    if obj_xy.ndim != 2 or obj_xy.shape[1] != 2 or hand_xy.shape != obj_xy.shape:
        raise ValueError(f"obj_xy and hand_xy must both be [N, 2]; got {obj_xy.shape} and {hand_xy.shape}")
    X = np.concatenate([obj_xy, np.ones((len(obj_xy), 1))], axis=1)  # [N, 3]
    if len(X) < 3 or np.linalg.matrix_rank(X) < 3:
        raise ValueError(f"obj_xy must hold >= 3 non-collinear positions to fit a 2-D map; got {len(X)}")
    coef, *_ = np.linalg.lstsq(X, hand_xy, rcond=None)  # [3, 2]
    resid = hand_xy - X @ coef
    return {"A": coef[:2].T.tolist(), "b": coef[2].tolist(),
            "residual_rms_cm": float(np.sqrt((resid ** 2).sum(1).mean()) * 100), "n": int(len(X))}


@torch.no_grad()
def grasp_rollouts(policy: Any, envs: Sequence[Any], region: str, seed: int, max_steps: int, device: str = "cpu") -> list[dict]:
    """Roll ``policy`` out on ``len(envs)`` evaluation layouts of ``region`` together (row k = layout k) for at most
    ``max_steps`` steps; per layout the hand and object at its first closing step (``None`` if it never closes),
    the object's rise by the end, and whether the task succeeded."""
    from argus_bench.evaluate import _actions_to_numpy, _reset_policy, eval_seeds, to_policy_observation

    plan = [eval_seeds(seed, region, k) for k in range(len(envs))]
    obs = [e.reset(options={"cameras": region, "object_seed": so, "camera_seed": sc})[0] for e, (so, sc) in zip(envs, plan)]
    _reset_policy(policy, [int(np.random.SeedSequence([so, sc]).generate_state(1)[0]) for so, sc in plan])
    start = [e.task.privileged()["objects"][0].copy() for e in envs]
    rows = [{"k": k, "object_seed": so, "grasp_step": None, "hand": None, "object": None, "success": False}
            for k, (so, _) in enumerate(plan)]
    done = [False] * len(envs)
    for t in range(max_steps):
        if all(done):
            break
        actions = _actions_to_numpy(policy.select_action(to_policy_observation(obs, envs[0].instruction, device)),
                                    len(envs), 4)
        for i, e in enumerate(envs):
            if done[i]:
                continue
            r = rows[i]
            if r["grasp_step"] is None and actions[i, 3] > CLOSING:  # the first closing command: where the grasp is
                r.update(grasp_step=t, hand=e.hand_pos().tolist(), object=e.task.privileged()["objects"][0].tolist())
            obs[i], _, terminated, truncated, info = e.step(actions[i])
            r["success"] = bool(info["is_success"])
            done[i] = terminated or truncated
    for r, e, s in zip(rows, envs, start):
        r["object_rise_m"] = float(e.task.privileged()["objects"][0][2] - s[2])
        r["lifted"] = r["object_rise_m"] > LIFT_M or r["success"]
    return rows


def summarise(rows: list[dict]) -> dict[str, Any]:
    """The probe's figures over the layouts that closed their gripper (see the module docstring)."""
    g = [r for r in rows if r["hand"] is not None]
    out: dict[str, Any] = {"layouts": len(rows), "closed": len(g), "lifted": float(np.mean([r["lifted"] for r in rows]))}
    if not g:
        return out
    hand, obj = np.array([r["hand"] for r in g]), np.array([r["object"] for r in g])
    off = (hand - obj) * 100
    out["offset_cm"] = {"mean": off.mean(0).round(3).tolist(), "rms": float(np.sqrt((off[:, :2] ** 2).sum(1).mean())),
                        "rms_xy_missed": _rms([o for o, r in zip(off, g) if not r["lifted"]]),
                        "rms_xy_lifted": _rms([o for o, r in zip(off, g) if r["lifted"]])}
    out["object_spread_cm"] = (obj[:, :2].std(0) * 100).round(3).tolist()
    if len(g) >= 3 and np.linalg.matrix_rank(np.c_[obj[:, :2], np.ones(len(g))]) == 3:
        out["map"] = fit_grasp_map(obj[:, :2], hand[:, :2])
    return out


def _rms(offsets: list[np.ndarray]) -> float | None:
    return float(np.sqrt(np.mean([(o[:2] ** 2).sum() for o in offsets]))) if offsets else None


ARGS = {"checkpoint": "", "expert": "false", "task": "", "region": "fixed", "layouts": "40", "seed": "0", "max_steps": "40",
        "out": "", "use_ema": "true"}


def parse_args(argv: Sequence[str]) -> dict[str, Any]:
    from argus_bench.evaluate import EVAL_CAMERAS

    a = parse_kv(argv, ARGS)
    expert = to_bool("expert", a["expert"])
    if expert == bool(a["checkpoint"]):
        raise ValueError(f"give checkpoint=<run>/checkpoints/last.pt or expert=true (with task=), one of them; got "
                         f"checkpoint={a['checkpoint']!r} expert={a['expert']!r}")
    if expert:
        from argus_bench.metaworld.tasks import TASKS

        if a["task"] not in TASKS:
            raise ValueError(f"task must be a Meta-World task {list(TASKS)} with expert=true; got {a['task']!r}")
    if a["region"] not in EVAL_CAMERAS:
        raise ValueError(f"region must be one of {list(EVAL_CAMERAS)}; got {a['region']!r}")
    return {"checkpoint": a["checkpoint"], "expert": expert, "task": a["task"], "region": a["region"],
            "layouts": to_int("layouts", a["layouts"], 3), "seed": to_int("seed", a["seed"]),
            "max_steps": to_int("max_steps", a["max_steps"], 1), "out": a["out"], "use_ema": to_bool("use_ema", a["use_ema"])}


def probe(a: dict[str, Any]) -> dict[str, Any]:
    """Run the probe of ``parse_args``'s arguments: the JSON it prints."""
    from argus_bench import make_env
    from argus_bench.evaluate import ExpertPolicy, portable_path

    meta: dict[str, Any] = {"region": a["region"], "seed": a["seed"], "max_steps": a["max_steps"]}
    if a["expert"]:
        task, size, policy = a["task"], 64, None
        meta["policy"] = "expert"
    else:
        from policies.evaluation import load_policy

        policy, ckpt = load_policy(a["checkpoint"], "cpu", a["use_ema"])
        task, size = str(ckpt["config"]["dataset"]["task"]), int(ckpt["signature"]["image_size"][0])
        if a["task"] and a["task"] != task:
            raise ValueError(f"task must be the checkpoint's training task {task!r} (or left out); got {a['task']!r}")
        meta.update(policy=portable_path(a["checkpoint"]), step=int(ckpt["step"]), train_seed=ckpt["config"].get("seed"),
                    method=ckpt["config"].get("method"), regime=ckpt["config"]["dataset"].get("regime"))
    envs = [make_env(task, image_size=size) for _ in range(a["layouts"])]
    try:
        rows = grasp_rollouts(policy or ExpertPolicy(envs), envs, a["region"], a["seed"], a["max_steps"])
    finally:
        for e in envs:
            e.close()
    return {"task": task, **meta, **summarise(rows), "rows": rows}


def main(argv: Sequence[str] | None = None) -> int:
    def body(a: dict[str, Any]) -> None:
        res = probe(a)
        text = json.dumps(res, indent=1)
        if a["out"]:
            atomic_write_text(text + "\n", a["out"])
        print(text)

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
