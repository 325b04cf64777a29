"""Meta-World diagnosis: how much of the object's table position a head's image input lets an encoder recover.

    python -m study position-probe task=<metaworld task> method=<study row> [region=fixed] [layouts=400] [test=40] \\
        [steps=1000] [seed=0] [out=FILE]
    python -m study position-probe checkpoint=<run>/checkpoints/last.pt [same] [fresh=true]   (the head's task and
                                                   row; also its own trained encoder, frozen; fresh=false: only that)

The grasp probe (``python -m study grasp-probe``) fits ``hand = A @ object + b`` to where a head closes its gripper;
``A`` well below ``I`` says the head follows only part of the object's displacement. This probe asks whether the
part it misses is in its input at all. On ``layouts`` start observations in ``region`` (object and cameras from
``argus_bench.evaluate.eval_seeds(PROBE_SEED, region, k)``: layouts no cell is scored on) and ``test`` held-out ones
(``eval_seeds(seed, region, k)``, ``k < 10`` a cell's own episodes), the row's preprocessing makes the views the head
would see, and a freshly initialised copy of the row's image encoder (same backbone, spatial softmax and crop) with a
linear read-out is trained ``steps`` steps (Adam, the recipe's 1e-3, batch 64) to regress the object's table
``x, y``, in two ways:

- ``crop=random``: the encoder's own training crop (random in training, centre at test), as the head is trained;
- ``crop=centre``: the centre crop throughout, so that a pixel means one table position in every sample.

On the held-out layouts (centre crop, as at inference) it reports the RMS error (cm) and the least-squares map
``predicted = A @ true + b`` (:func:`study.diagnosis.grasp_probe.fit_grasp_map`; ``A = I``: the position is read,
``A = 0``: the mean is guessed), and the same on the training layouts. A random crop shifts the image, and with it
the object, by up to ``(1 - ratio) * size`` pixels independently of where the object is: an encoder that cannot
anchor the object to something fixed in the view learns the shrunken map that noise of that size leaves. With
``checkpoint=``, the head's trained encoder (frozen) is also read out by ridge regression, from its features of
centre-cropped views (``frozen``) and of randomly cropped ones (``frozen_random_crop``: the features its action head
was trained on); ``fresh=false``: only those read-outs, not the two fresh encoders.
Writes ``out`` (JSON) when given and prints it.
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from argus.cli import parse_kv, to_bool, to_int
from study.diagnosis import json_probe_main, load_head
from study.diagnosis.grasp_probe import fit_grasp_map

__all__ = ["PROBE_SEED", "collect", "frozen_readout", "main", "train_regressor"]

PROBE_SEED = 7
"""The evaluation-seed stream of the probe's training layouts (0 reports, 1 validates: neither)."""


def _build(a: dict[str, Any]):
    """(policy, task, camera image size, meta): a checkpoint's trained head, or a fresh one of ``method`` built from the config."""
    if a["checkpoint"]:
        from argus_bench.evaluate import portable_path
        policy, ckpt, task, size = load_head(a["checkpoint"], a["task"])
        return policy, task, size, {"policy": portable_path(a["checkpoint"]), "step": int(ckpt["step"]),
                                    "method": ckpt["config"].get("method")}
    from hydra import compose, initialize_config_dir
    from runner.build import _instantiate
    from runner.build import make_policy
    from study.paths import config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["experiment=cpu_metaworld", f"row={a['method']}", f"dataset.task={a['task']}"])
    preprocess = _instantiate(cfg.preprocess, "preprocess")
    pcfg = _instantiate(cfg.policy, "policy")
    pcfg.preprocess = dict(cfg.preprocess)
    size = int(cfg.dataset.generate.image_size)
    # state (hand x, y, z, gripper) and action sizes of the Meta-World schema; stats are not used here
    return make_policy(pcfg, preprocess, 4, 4, (size, size)), a["task"], size, {"policy": None, "method": a["method"]}


@torch.no_grad()
def collect(policy: Any, task: str, region: str, seeds: Sequence[tuple[int, int]], size: int) -> tuple[torch.Tensor, np.ndarray]:
    """The head's views ``[N, V, C, h, w]`` at the start of each layout ``(object_seed, camera_seed)`` and the
    object's table position ``[N, 2]`` (m)."""
    from argus_bench import make_env
    from argus_bench.evaluate import to_policy_observation

    env = make_env(task, image_size=size)
    views, xy = [], []
    try:
        for so, sc in seeds:
            obs, _ = env.reset(options={"cameras": region, "object_seed": so, "camera_seed": sc})
            batch = {k: v[:, None] if torch.is_tensor(v) else v  # one observation step: [B, T=1, ...]
                     for k, v in to_policy_observation(obs, env.instruction).items()}
            views.append(policy.preprocess(batch)["views"][:, -1])  # [1, V, C, h, w]: the last observation step
            xy.append(env.task.privileged()["objects"][0][:2].copy())
    finally:
        env.close()
    return torch.cat(views), np.array(xy)


def _encoders(policy: Any) -> list[nn.Module]:
    enc = policy.model.rgb_encoder
    return list(enc) if isinstance(enc, nn.ModuleList) else [enc]


def _encode(encoders: Sequence[nn.Module], views: torch.Tensor) -> torch.Tensor:
    """``views [B, V, C, h, w]`` -> features ``[B, V * F]``: one encoder per view, or one shared (as the head does)."""
    if len(encoders) == 1:
        B, V = views.shape[:2]
        return encoders[0](views.flatten(0, 1)).reshape(B, -1)
    return torch.cat([e(views[:, i]) for i, e in enumerate(encoders)], dim=1)


def _reinit(module: nn.Module) -> None:
    for m in module.modules():
        if m is not module and hasattr(m, "reset_parameters"):
            m.reset_parameters()


def _score(pred: np.ndarray, true: np.ndarray) -> dict[str, Any]:
    m = fit_grasp_map(true, pred)
    return {"rms_cm": float(np.sqrt(((pred - true) ** 2).sum(1).mean()) * 100), "A": m["A"], "b": m["b"]}


def train_regressor(policy: Any, train: tuple[torch.Tensor, np.ndarray], test: tuple[torch.Tensor, np.ndarray],
                    steps: int, crop: str, seed: int = 0) -> dict[str, Any]:
    """A fresh copy of ``policy``'s image encoder + a linear read-out, trained to regress the object's ``x, y``
    (``crop``: ``random`` = the encoder's own training crop, ``centre`` = its centre crop); scored centre-cropped."""
    if crop not in ("random", "centre"):
        raise ValueError(f"crop must be 'random' or 'centre'; got {crop!r}")
    torch.manual_seed(seed)
    encoders = nn.ModuleList(copy.deepcopy(_encoders(policy)))
    _reinit(encoders)
    if crop == "centre":
        for e in encoders:
            if getattr(e, "do_crop", False):
                e.maybe_random_crop = e.center_crop
    (xv, xy), (tv, ty) = train, test
    mu, sd = xy.mean(0), xy.std(0) + 1e-9
    target = torch.as_tensor((xy - mu) / sd, dtype=torch.float32)
    head = nn.Linear(_encode(encoders, xv[:2]).shape[1], 2)
    opt = torch.optim.Adam([*encoders.parameters(), *head.parameters()], lr=1e-3)
    g = torch.Generator().manual_seed(seed)
    encoders.train()
    for _ in range(steps):
        idx = torch.randint(len(xv), (min(64, len(xv)),), generator=g)
        loss = ((head(_encode(encoders, xv[idx])) - target[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    encoders.eval()
    with torch.no_grad():
        def predict(v: torch.Tensor) -> np.ndarray:
            return torch.cat([head(_encode(encoders, c)) for c in v.split(64)]).numpy() * sd + mu

        return {"crop": crop, "final_loss": float(loss), "test": _score(predict(tv), ty), "train": _score(predict(xv), xy)}


@torch.no_grad()
def frozen_readout(policy: Any, train: tuple[torch.Tensor, np.ndarray], test: tuple[torch.Tensor, np.ndarray],
                   ridge: float = 1e-2, crop: str = "centre", seed: int = 0) -> dict[str, Any]:
    """Ridge regression from the head's own trained encoder features to the object's x, y: ``crop=centre`` its
    inference crop, ``crop=random`` its training crop on every sample (fit and scored on such features, the inputs
    its action head was trained on)."""
    if crop not in ("random", "centre"):
        raise ValueError(f"crop must be 'random' or 'centre'; got {crop!r}")
    encoders = _encoders(policy)
    centre = [e.center_crop if getattr(e, "do_crop", False) else None for e in encoders]
    try:
        for e in encoders:
            e.eval()
            if crop == "random" and getattr(e, "do_crop", False):
                e.center_crop = e.maybe_random_crop  # eval mode calls center_crop; restored below
        torch.manual_seed(seed)
        chunk = 1 if crop == "random" else 64  # torchvision's RandomCrop draws one offset per call: one per sample here
        f_tr, f_te = (torch.cat([_encode(encoders, c) for c in v.split(chunk)]).double().numpy() for v in (train[0], test[0]))
    finally:
        for e, c in zip(encoders, centre):
            if c is not None:
                e.center_crop = c
    mu, sd = f_tr.mean(0), f_tr.std(0) + 1e-6
    X = np.c_[(f_tr - mu) / sd, np.ones(len(f_tr))]
    W = np.linalg.solve(X.T @ X + ridge * len(X) * np.eye(X.shape[1]), X.T @ train[1])
    pred = np.c_[(f_te - mu) / sd, np.ones(len(f_te))] @ W
    return {"ridge": ridge, "crop": crop, "test": _score(pred, test[1]), "train": _score(X @ W, train[1])}


ARGS = {"checkpoint": "", "task": "", "method": "", "region": "fixed", "layouts": "400", "test": "40", "steps": "1000",
        "seed": "0", "out": "", "fresh": "true"}


def parse_args(argv: Sequence[str]) -> dict[str, Any]:
    from argus_bench.evaluate import EVAL_CAMERAS
    from argus_bench.metaworld.tasks import TASKS
    from study.rows import rows

    a = parse_kv(argv, ARGS)
    if bool(a["checkpoint"]) == bool(a["method"]):
        raise ValueError(f"give checkpoint=<run>/checkpoints/last.pt or method=<study row> (with task=), one of them; got "
                         f"checkpoint={a['checkpoint']!r} method={a['method']!r}")
    if a["method"]:
        if a["method"] not in rows():
            raise ValueError(f"method must be a study row {sorted(rows())}; got {a['method']!r}")
        if a["task"] not in TASKS:
            raise ValueError(f"task must be a Meta-World task {list(TASKS)} with method=; got {a['task']!r}")
    if a["region"] not in EVAL_CAMERAS:
        raise ValueError(f"region must be one of {list(EVAL_CAMERAS)}; got {a['region']!r}")
    fresh = to_bool("fresh", a["fresh"])
    if not fresh and not a["checkpoint"]:
        raise ValueError(f"fresh=false leaves nothing to probe without checkpoint=; got method={a['method']!r} fresh=false")
    return {**a, "layouts": to_int("layouts", a["layouts"], 8), "test": to_int("test", a["test"], 3),
            "steps": to_int("steps", a["steps"], 1), "seed": to_int("seed", a["seed"]), "fresh": fresh}


def probe(a: dict[str, Any]) -> dict[str, Any]:
    """Run the probe of ``parse_args``'s arguments: the JSON it prints."""
    from argus_bench.evaluate import eval_seeds

    policy, task, size, meta = _build(a)
    policy.eval()
    train = collect(policy, task, a["region"], [eval_seeds(PROBE_SEED, a["region"], k) for k in range(a["layouts"])], size)
    test = collect(policy, task, a["region"], [eval_seeds(a["seed"], a["region"], k) for k in range(a["test"])], size)
    out: dict[str, Any] = {"task": task, **meta, "region": a["region"], "seed": a["seed"], "layouts": a["layouts"],
                           "test_layouts": a["test"], "steps": a["steps"], "view_shape": list(train[0].shape[1:]),
                           "object_spread_cm": (train[1].std(0) * 100).round(3).tolist(),
                           "fresh": [train_regressor(policy, train, test, a["steps"], c) for c in ("random", "centre")]
                           if a["fresh"] else []}
    if a["checkpoint"]:
        out["frozen"] = frozen_readout(policy, train, test)
        out["frozen_random_crop"] = frozen_readout(policy, train, test, crop="random")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    return json_probe_main(argv, parse_args, probe, __doc__)


if __name__ == "__main__":
    sys.exit(main())
