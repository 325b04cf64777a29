"""Meta-World diagnosis: where a head closes its gripper, against where the object is.

    python -m study grasp-probe checkpoint=<run>/checkpoints/last.pt [region=fixed] [layouts=40] [seed=0] \\
        [max_steps=40] [starts=eval|train] [out=FILE]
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
``starts=train`` (a checkpoint only) rolls out from the head's first ``layouts`` training demonstrations instead
(layout and cameras reset from the seeds its dataset recorded, ``region`` unused): a head that follows the object
there but not on held-out layouts has learned its layouts, one that does not follow it on either has not learned
to read it. Writes ``out`` (JSON) when given and prints it.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from argus.cli import parse_kv, to_bool, to_int
from study.diagnosis import json_probe_main, load_head

__all__ = ["eval_starts", "fit_grasp_map", "grasp_rollouts", "main", "train_starts"]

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
def eval_starts(seed: int, region: str, n: int) -> list[dict[str, Any]]:
    """The first ``n`` evaluation layouts of ``region`` (episode k of a cell is start k): ``reset`` keyword
    arguments and the policy's sampling seed, as the evaluation loop draws them."""
    from argus_bench.evaluate import eval_seeds

    out = []
    for k in range(n):
        so, sc = eval_seeds(seed, region, k)
        out.append({"reset": {"options": {"cameras": region, "object_seed": so, "camera_seed": sc}}, "object_seed": so,
                    "noise_seed": int(np.random.SeedSequence([so, sc]).generate_state(1)[0])})
    return out


def train_starts(root: str | Path, n: int) -> list[dict[str, Any]]:
    """The starts of the first ``n`` demonstrations of the dataset at ``root``: each was recorded from
    ``reset(seed=s, options={"cameras": regime})`` with its recorded seed ``s`` (``argus_bench.dataset``)."""
    from argus_bench.dataset import read_marker

    marker = read_marker(root)
    if marker is None:
        raise ValueError(f"starts=train needs the head's training dataset at {str(root)!r} (its meta/argus_bench.json); "
                         "it is missing or incomplete: regenerate it with the checkpoint's train.py command")
    episodes, regime = marker["episodes"], marker["config"]["regime"]
    if len(episodes) < n:
        raise ValueError(f"layouts must be at most the dataset's {len(episodes)} demonstrations with starts=train; got {n}")
    return [{"reset": {"seed": int(e["seed"]), "options": {"cameras": regime}}, "object_seed": int(e["seed"]),
             "noise_seed": int(e["seed"])} for e in episodes[:n]]


def grasp_rollouts(policy: Any, envs: Sequence[Any], starts: Sequence[dict[str, Any]], max_steps: int,
                   device: str = "cpu") -> list[dict]:
    """Roll ``policy`` out from ``starts`` (:func:`eval_starts` or :func:`train_starts`, one per env; row k = start k)
    together for at most ``max_steps`` steps; per start the hand and object at its first closing step (``None`` if it
    never closes), the object's rise by the end, and whether the task succeeded."""
    from argus_bench.evaluate import _actions_to_numpy, _reset_policy, to_policy_observation

    if len(starts) != len(envs):
        raise ValueError(f"starts must have one entry per env ({len(envs)}); got {len(starts)}")
    obs = [e.reset(**s["reset"])[0] for e, s in zip(envs, starts)]
    _reset_policy(policy, [s["noise_seed"] for s in starts])
    start = [e.task.privileged()["objects"][0].copy() for e in envs]
    rows = [{"k": k, "object_seed": s["object_seed"], "grasp_step": None, "hand": None, "object": None, "success": False}
            for k, s in enumerate(starts)]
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
        "out": "", "use_ema": "true", "starts": "eval"}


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
    if a["starts"] not in ("eval", "train") or (a["starts"] == "train" and expert):
        raise ValueError(f"starts must be 'eval' or, with checkpoint=, 'train' (its training demonstrations); got "
                         f"starts={a['starts']!r}{' with expert=true' if expert else ''}")
    return {"checkpoint": a["checkpoint"], "expert": expert, "task": a["task"], "region": a["region"],
            "layouts": to_int("layouts", a["layouts"], 3), "seed": to_int("seed", a["seed"]),
            "max_steps": to_int("max_steps", a["max_steps"], 1), "out": a["out"], "use_ema": to_bool("use_ema", a["use_ema"]),
            "starts": a["starts"]}


def probe(a: dict[str, Any]) -> dict[str, Any]:
    """Run the probe of ``parse_args``'s arguments: the JSON it prints."""
    from argus_bench import make_env
    from argus_bench.evaluate import ExpertPolicy, portable_path

    meta: dict[str, Any] = {"region": a["region"], "seed": a["seed"], "max_steps": a["max_steps"]}
    if a["expert"]:
        task, size, policy = a["task"], 64, None
        meta["policy"] = "expert"
    else:
        policy, ckpt, task, size = load_head(a["checkpoint"], a["task"], a["use_ema"])
        meta.update(policy=portable_path(a["checkpoint"]), step=int(ckpt["step"]), train_seed=ckpt["config"].get("seed"),
                    method=ckpt["config"].get("method"), regime=ckpt["config"]["dataset"].get("regime"))
    if a["starts"] == "train":
        root = ckpt["config"]["dataset"]["root"]
        starts = train_starts(root, a["layouts"])
        meta.update(starts="train", dataset=portable_path(root))
        del meta["region"], meta["seed"]
    else:
        starts = eval_starts(a["seed"], a["region"], a["layouts"])
    envs = [make_env(task, image_size=size) for _ in range(a["layouts"])]
    try:
        rows = grasp_rollouts(policy or ExpertPolicy(envs), envs, starts, a["max_steps"])
    finally:
        for e in envs:
            e.close()
    return {"task": task, **meta, **summarise(rows), "rows": rows}


def main(argv: Sequence[str] | None = None) -> int:
    return json_probe_main(argv, parse_args, probe, __doc__)


if __name__ == "__main__":
    sys.exit(main())
