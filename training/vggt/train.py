"""Train or fine-tune VGGT on multi-view RGB-D LeRobot datasets.

    python -m training.vggt.train data.roots=[data/bench_pick_place_diverse] model.config=<config.json> \
        [model.weights=<file | hub id | exported dir>] [model.freeze=['*aggregator*']] [steps=...] [resume=true]

Configured with Hydra (``configs/vggt_finetune.yaml``). Any :class:`~argus.models.vggt.VGGTConfig` (the
tiny reference to the 1B model), from scratch or from weights, parts frozen by ``fnmatch`` patterns over
module names (the official fine-tuning default freezes ``*aggregator*``). The official losses
(:mod:`training.vggt.losses`), AdamW with linear warm-up and cosine decay, per-module gradient
clipping (aggregator, camera, depth, point: each at ``optim.grad_clip``), bf16 autocast of the
aggregator on CUDA, optional EMA (:class:`training.engine.EMA`, the policy trainer's: decay
``min((1 + s) / (10 + s), ema.decay)`` after ``s`` updates, or with ``+ema.warmup=true`` the
``1 - (1 + s) ** -ema.power`` warm-up). Every ``save_freq`` steps an atomic checkpoint; ``resume=true``
continues exactly (data order and augmentation are functions of (seed, epoch, index); the RNG,
optimizer, scheduler and EMA states are restored; :mod:`training.engine` holds the checkpoint, schedule,
EMA and metrics-log code both trainers share). At the end the model (EMA if enabled) is exported
to ``<output_dir>/export``: ``config.json`` + ``model.safetensors`` + ``argus_vggt.json`` (the input
size), which ``argus.reconstruction.VGGTReconstruction("<dir>")`` loads strictly. Held-out episodes
(every ``data.holdout_every``-th) are evaluated (:func:`evaluate`) into ``eval.json``.
"""

from __future__ import annotations

import fnmatch
import json
import logging
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from argus.cli import run
from argus.geometry import rotation_angle_deg
from argus.io import atomic_write_text, json_hash
from argus.models.vggt.calibration import known_cameras_in_baseline_units
from argus.models.vggt.config import VGGTConfig
from argus.models.vggt.loading import EXPORT_META
from argus.models.vggt.model import VGGT
from argus.models.vggt.pose_encoding import pose_encoding_to_extri_intri
from training.configs import config_dir
from training.engine import (
    EMA, MetricsLog, load_checkpoint, lr_schedule, restore_training_state, save_checkpoint, seed_everything, training_state,
)
from training.vggt.data import MultiViewFrames
from training.vggt.losses import VGGTLoss

__all__ = ["CHECKPOINT_FORMAT", "EXPORT_META", "build_model", "evaluate", "export_model", "finetune", "freeze_modules"]

log = logging.getLogger("argus.vggt.finetune")

CHECKPOINT_FORMAT = "argus-vggt-finetune/1"
CLIP_GROUPS = ("aggregator", "camera_head", "depth_head", "point_head")


def build_model(config: str | Path | Mapping[str, Any] | VGGTConfig, weights: str | Path | None = None,
                calibration_adapter: bool | None = None) -> VGGT:
    """A trainable VGGT with the camera, depth and point heads, from scratch or from ``weights`` (strict; a plain
    checkpoint under a calibration adapter leaves the adapter at zero). ``calibration_adapter``: overrides the
    config's (None: as the config says)."""
    if isinstance(config, VGGTConfig):
        cfg = config
    elif isinstance(config, Mapping):
        cfg = VGGTConfig.from_dict(dict(config))
    else:
        p = Path(config)
        if p.is_dir():
            p = p / "config.json"
        if not p.is_file():
            raise ValueError(f"model.config must be a VGGT config.json (or a directory holding one); got {str(config)!r}")
        cfg = VGGTConfig.from_json(p)
    if calibration_adapter is not None:
        import dataclasses

        cfg = dataclasses.replace(cfg, calibration_adapter=bool(calibration_adapter))
    if weights is None:
        model = VGGT(cfg)
    else:
        w = Path(str(weights))
        src = w / "model.safetensors" if w.is_dir() else weights
        model = VGGT.from_pretrained(src, cfg, heads=("camera", "depth", "point"))
    return model.train().requires_grad_(True)


def freeze_modules(model: nn.Module, patterns: Sequence[str]) -> list[str]:
    """Freeze (no gradient, eval mode) every module whose name matches one of ``patterns`` (fnmatch);
    returns the matched top-most names. A pattern that matches nothing is an error (a typo would train all)."""
    frozen: list[str] = []
    for pat in patterns:
        hits = [n for n, _ in model.named_modules() if n and fnmatch.fnmatch(n, pat)]
        if not hits:
            raise ValueError(f"model.freeze pattern {pat!r} matches no module (top-level: {[n for n, _ in model.named_children()]})")
        for n in hits:
            if not any(n.startswith(f + ".") or n == f for f in frozen):
                frozen = [f for f in frozen if not f.startswith(n + ".")] + [n]
    for n in frozen:
        model.get_submodule(n).requires_grad_(False)
    return sorted(frozen)


def _collate(items: list[dict[str, Tensor]]) -> dict[str, Tensor]:
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


def _batches(n: int, bs: int, seed: int, epoch: int) -> list[list[int]]:
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(int(seed) * 1_000_003 + int(epoch))).tolist()
    return [perm[i:i + bs] for i in range(0, n - bs + 1, bs)]


@torch.no_grad()
def evaluate(model: VGGT, dataset: MultiViewFrames, batch_size: int = 8, device: torch.device | str = "cpu") -> dict[str, float]:
    """Held-out metrics, the predictions brought to metres by equation 1's scale (real / predicted baseline
    between the first two views): depth AbsRel and delta < 1.25 over valid pixels, relative camera rotation
    error (degrees) and translation error (m, and its direction in degrees) of views 1.. w.r.t. view 0.
    With two views the scale fixes view 1's baseline length, so its translation error measures the
    direction only; depth AbsRel is the metric test of the scale (ARGUS's use of the cloud)."""
    model.eval()
    absrel, d1, n_pix, rot, trans, tdir = 0.0, 0.0, 0, [], [], []
    for s in range(0, len(dataset), batch_size):
        b = _collate([dataset[(i, dataset.min_views)] for i in range(s, min(s + batch_size, len(dataset)))])
        b = {k: v.to(device) for k, v in b.items()}
        out = model(b["images"], heads=("camera", "depth"), frames_chunk_size=None, check_inputs=False, **calibration_kwargs(model, b))
        H, W = b["images"].shape[-2:]
        extr, _ = pose_encoding_to_extri_intri(out["pose_enc"], (H, W))  # camera <- model (first camera)
        gt_rel = b["T_cam_world"] @ torch.linalg.inv(b["T_cam_world"][:, :1])
        base_gt = gt_rel[:, 1, :3, 3].norm(dim=-1)
        # predicted camera 1 centre in the model frame: -R^T t; its distance from camera 0 (at the origin)
        c1 = -(extr[:, 1, :3, :3].transpose(-1, -2) @ extr[:, 1, :3, 3:])[..., 0]
        c0 = -(extr[:, 0, :3, :3].transpose(-1, -2) @ extr[:, 0, :3, 3:])[..., 0]
        if model.config.calibration_adapter:  # depth in units of the known largest baseline: no scale to estimate
            scale = known_cameras_in_baseline_units(b["T_cam_world"])[1]
        else:
            scale = base_gt / (c1 - c0).norm(dim=-1).clamp(min=1e-9)  # equation 1
        pred = out["depth"][..., 0] * scale[:, None, None, None]
        v = b["valid"]
        r = pred[v] / b["depth"][v]
        absrel += float(((pred[v] - b["depth"][v]).abs() / b["depth"][v]).sum())
        d1 += float((torch.maximum(r, 1 / r.clamp(min=1e-9)) < 1.25).sum())
        n_pix += int(v.sum())
        R_pred = extr[:, 1:, :3, :3] @ extr[:, :1, :3, :3].transpose(-1, -2)
        R_gt = gt_rel[:, 1:, :3, :3]
        rot.append(rotation_angle_deg(R_pred.transpose(-1, -2) @ R_gt).flatten())
        t_pred = (extr[:, 1:, :3, 3] - (R_pred @ extr[:, :1, :3, 3:])[..., 0]) * scale[:, None, None]
        t_gt = gt_rel[:, 1:, :3, 3]
        trans.append((t_pred - t_gt).norm(dim=-1).flatten())
        cos = (t_pred * t_gt).sum(-1) / (t_pred.norm(dim=-1) * t_gt.norm(dim=-1)).clamp(min=1e-9)
        tdir.append(torch.rad2deg(torch.arccos(cos.clamp(-1, 1))).flatten())
    rot_t, trans_t, tdir_t = torch.cat(rot), torch.cat(trans), torch.cat(tdir)
    return {"samples": len(dataset), "depth_abs_rel": absrel / max(n_pix, 1), "depth_delta1": d1 / max(n_pix, 1),
            "rotation_error_deg_mean": float(rot_t.mean()), "rotation_error_deg_median": float(rot_t.median()),
            "translation_error_m_mean": float(trans_t.mean()), "translation_error_m_median": float(trans_t.median()),
            "translation_direction_error_deg_median": float(tdir_t.median())}


def calibration_kwargs(model: VGGT, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """The known cameras a calibration-conditioned model is given (nothing for a plain one): ``T_cam_first``
    with translations in units of the largest baseline (as :class:`~argus.reconstruction.VGGTReconstruction`
    gives them), and the batch's intrinsics (VGGT's pixel convention)."""
    if not model.config.calibration_adapter:
        return {}
    return {"extrinsics": known_cameras_in_baseline_units(batch["T_cam_world"])[0], "intrinsics": batch["K"]}


def export_model(model: VGGT, out_dir: str | Path, image_size: Sequence[int], extra: Mapping[str, Any] | None = None) -> Path:
    """``config.json`` + ``model.safetensors`` (camera, depth and point heads) + :data:`EXPORT_META`."""
    from safetensors.torch import save_file

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(json.dumps(model.config.to_dict(), indent=2), out / "config.json")
    tmp = out / ".model.safetensors.tmp"
    save_file({k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}, str(tmp))
    tmp.replace(out / "model.safetensors")
    h, w = (int(s) for s in image_size)
    meta = {"format": "argus-vggt/1", "image_width": w, "image_size": [h, w], "mode": "crop",
            "calibration_conditioned": bool(model.config.calibration_adapter), **(dict(extra or {}))}
    atomic_write_text(json.dumps(meta, indent=1, default=str), out / EXPORT_META)
    return out


def _episodes(root: str, every: int) -> tuple[list[int], list[int]]:
    info = json.loads((Path(root) / "meta" / "info.json").read_text())
    n = int(info["total_episodes"])
    is_held = [bool(every) and e % every == every - 1 for e in range(n)]
    return [e for e in range(n) if not is_held[e]], [e for e in range(n) if is_held[e]]


def _run_hash(cfg: Mapping[str, Any]) -> str:
    """What an exact resume must keep: everything but where output goes, logging, evaluation and device."""
    keep = {k: v for k, v in cfg.items() if k not in ("output_dir", "resume", "log_freq", "save_freq", "evaluate", "export",
                                                      "device", "stop_after", "torch_threads")}
    keep["model"] = {k: v for k, v in dict(cfg.get("model") or {}).items() if k != "config"}  # config: compared key by key
    return json_hash(keep)


def finetune(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Run (or resume) one training as configured (the resolved ``configs/vggt_finetune.yaml``)."""
    out_dir = Path(str(cfg["output_dir"]))
    out_dir.mkdir(parents=True, exist_ok=True)
    steps, bs, seed = int(cfg["steps"]), int(cfg["batch_size"]), int(cfg["seed"])
    if steps < 1 or bs < 1:
        raise ValueError(f"steps and batch_size must be >= 1; got steps={steps}, batch_size={bs}")
    dev = torch.device(cfg.get("device") or ("cuda" if torch.cuda.is_available() else "cpu"))
    if cfg.get("torch_threads"):  # one per job when jobs share the cores: oversubscribed OpenMP threads spin
        torch.set_num_threads(int(cfg["torch_threads"]))
    d, m, o = cfg["data"], cfg["model"], cfg["optim"]
    roots = [str(r) for r in d["roots"]]
    splits = [_episodes(r, int(d.get("holdout_every") or 0)) for r in roots]
    common = dict(image_size=tuple(d["image_size"]), min_views=int(d["min_views"]), max_views=int(d["max_views"]),
                  frame_stride=int(d["frame_stride"]), seed=seed)
    train_set = MultiViewFrames(roots, episodes=[s[0] for s in splits], augment=bool(d["augment"]),
                                max_zoom=float(d["max_zoom"]), color_jitter=float(d["color_jitter"]), **common)
    held = [s[1] for s in splits]
    val_set = MultiViewFrames(roots, episodes=held, augment=False, **common) if any(held) else None

    seed_everything(seed)
    model = build_model(m["config"], m.get("weights"), m.get("calibration_adapter")).to(dev)
    freeze = list(m.get("freeze") or [])
    if m.get("freeze_base"):  # train the calibration adapter alone on a pretrained VGGT
        if not model.config.calibration_adapter:
            raise ValueError("model.freeze_base needs a calibration adapter (model.calibration_adapter=true); got a plain VGGT")
        freeze += [n for n, _ in model.named_children() if n != "aggregator"]
        freeze += [f"aggregator.{n}" for n, _ in model.aggregator.named_children() if n != "calibration"]
    frozen = freeze_modules(model, freeze)
    if m.get("freeze_base"):  # the aggregator's own tokens too (parameters, not modules)
        model.aggregator.camera_token.requires_grad_(False)
        model.aggregator.register_token.requires_grad_(False)
    params = [p for p in model.parameters() if p.requires_grad]
    if not params:
        raise ValueError(f"model.freeze {list(m.get('freeze') or [])} leaves nothing to train")
    opt = torch.optim.AdamW(params, lr=float(o["lr"]), weight_decay=float(o["weight_decay"]), betas=tuple(o.get("betas", (0.9, 0.999))))
    warm = int(round(float(o["warmup_fraction"]) * steps))
    # linear warm-up from lr / warm (the first step trains), cosine decay to lr_floor
    sched = lr_schedule(opt, "cosine", max(1, warm), steps, float(o["lr_floor"]) / float(o["lr"]), first_step_trains=True)
    e = cfg.get("ema") or {}
    ema = EMA(params, decay=float(e["decay"]), use_ema_warmup=bool(e.get("warmup", False)),
              power=float(e.get("power", 2 / 3))) if e.get("enabled") else None
    loss_fn = VGGTLoss(**{"scale_by": "baseline" if model.config.calibration_adapter else "points", **dict(cfg.get("loss") or {})})
    heads = tuple(h for h, w in (("camera", loss_fn.camera_weight), ("depth", loss_fn.depth_weight), ("point", loss_fn.point_weight)) if w)
    groups = {g: [p for n, p in model.named_parameters() if p.requires_grad and n.startswith(g + ".")] for g in CLIP_GROUPS}

    ckpt_path = out_dir / "checkpoints" / "last.pt"
    model_cfg = model.config.to_dict()
    step, epoch, batch_in_epoch, seconds = 0, 0, 0, 0.0
    metrics = MetricsLog(out_dir / "metrics.jsonl")
    resumed = bool(cfg.get("resume") and ckpt_path.exists())
    if resumed:
        ck = load_checkpoint(ckpt_path, CHECKPOINT_FORMAT, "a VGGT fine-tuning checkpoint")
        if ck.get("run_hash") not in (None, _run_hash(cfg)):
            raise ValueError(f"checkpoint {ckpt_path} was trained with another configuration (data, views, loss, optim, "
                             "batch_size, steps or seed differ); resume needs the same, or use another output_dir")
        if ck["model_config"] != model_cfg:
            diff = sorted(k for k in set(ck["model_config"]) | set(model_cfg) if ck["model_config"].get(k) != model_cfg.get(k))
            raise ValueError(f"checkpoint {ckpt_path} is of another VGGT config (differs in {diff}): "
                             f"{ {k: ck['model_config'].get(k) for k in diff} } vs { {k: model_cfg.get(k) for k in diff} }")
        model.load_state_dict(ck["model"])
        step, epoch, batch_in_epoch = restore_training_state(ck, opt, sched, ema)  # optimizer, scheduler, EMA, RNG
        seconds = float(ck.get("seconds", 0.0))
        log.info("resumed from %s at step %d", ckpt_path, step)
    metrics.reset(step if resumed else None)  # drop lines past the checkpoint (written after it, before the crash)

    def save() -> None:
        save_checkpoint(ckpt_path, CHECKPOINT_FORMAT, training_state(step, epoch, batch_in_epoch, model.state_dict(), opt, sched, ema),
                        model_config=model_cfg, run_hash=_run_hash(cfg), seconds=seconds + time.perf_counter() - t0,
                        config=json.loads(json.dumps(cfg, default=str)))

    log.info("VGGT %.2fM parameters (%.2fM trained; frozen: %s), %d training samples, %s held out", 
             sum(p.numel() for p in model.parameters()) / 1e6, sum(p.numel() for p in params) / 1e6, frozen or "none",
             len(train_set), len(val_set) if val_set is not None else 0)
    t0, losses = time.perf_counter(), []
    model.train()
    for n in frozen:  # frozen modules stay in eval mode (the official freeze locks them)
        model.get_submodule(n).eval()
    clip = float(o.get("grad_clip") or 0)
    batches_epoch, batches = None, []
    with metrics:
        while step < steps:
            if batches_epoch != epoch:  # the data order is a function of (seed, epoch): drawn once per epoch
                train_set.set_epoch(epoch)
                batches, batches_epoch = _batches(len(train_set), bs, seed, epoch), epoch
            if not batches:
                raise ValueError(f"batch_size must be <= the {len(train_set)} training samples; got {bs}")
            if batch_in_epoch >= len(batches):
                epoch, batch_in_epoch = epoch + 1, 0
                continue
            idx = batches[batch_in_epoch]
            S = train_set.views_for_batch(batch_in_epoch)
            batch = {k: v.to(dev) for k, v in _collate([train_set[(i, S)] for i in idx]).items()}
            out = model(batch["images"], heads=heads, frames_chunk_size=None, check_inputs=False, **calibration_kwargs(model, batch))
            loss, logs = loss_fn(out, batch)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"loss is {float(loss)} at step {step + 1}; lower optim.lr")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if clip > 0:
                for ps in groups.values():
                    if ps:
                        torch.nn.utils.clip_grad_norm_(ps, clip)
            opt.step()
            sched.step()
            if ema is not None:
                ema.step(params)
            step, batch_in_epoch = step + 1, batch_in_epoch + 1
            losses.append(logs["loss"])
            metrics.write({"step": step, "views": S, "lr": sched.get_last_lr()[0], **logs})
            if step % int(cfg["log_freq"]) == 0:
                log.info("step %d loss %.4f (camera %.4f, depth conf %.4f)", step, logs["loss"], logs.get("loss_camera", 0),
                         logs.get("loss_conf_depth", 0))
            if step % int(cfg["save_freq"]) == 0 or step == steps:
                save()
            if cfg.get("stop_after") and step == int(cfg["stop_after"]):  # tests: a run killed after this step
                save()
                return {"steps": step, "losses": losses, "checkpoint": str(ckpt_path), "model": model, "stopped": True}
    if ema is not None:  # training is over: the averages replace the weights (no second copy of the model)
        ema.copy_to(params)
    result: dict[str, Any] = {"steps": step, "losses": losses, "checkpoint": str(ckpt_path), "model": model,
                              "seconds": seconds + time.perf_counter() - t0}
    if val_set is not None and cfg.get("evaluate", True):
        ev = evaluate(model, val_set, device=dev)
        atomic_write_text(json.dumps(ev, indent=1), out_dir / "eval.json")
        log.info("held-out: %s", ev)
        result["eval"] = ev
    if cfg.get("export", True):
        result["export"] = str(export_model(model, out_dir / "export", d["image_size"], {
            "steps": step, "train_seconds": result["seconds"], "data": roots, "eval": result.get("eval"),
            "init": str(m["weights"]) if m.get("weights") else None}))
    return result


def main(argv: Sequence[str] | None = None) -> int:
    """Hydra entry point (``configs/vggt_finetune.yaml``)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    logging.basicConfig(level=logging.INFO, format="[%(name)s] %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    def body() -> None:
        cfg_dir = config_dir()
        if not (cfg_dir / "vggt_finetune.yaml").is_file():
            raise ValueError(f"configs/vggt_finetune.yaml not found under {cfg_dir}: run from the repository checkout")
        with initialize_config_dir(config_dir=str(cfg_dir), version_base="1.3"):
            cfg = OmegaConf.to_container(compose("vggt_finetune", overrides=args), resolve=True)
        res = finetune(cfg)
        print(json.dumps({"steps": res["steps"], "final_loss": res["losses"][-1] if res["losses"] else None,
                          "export": res.get("export"), "eval": res.get("eval")}, indent=1))

    return run(body)


if __name__ == "__main__":
    sys.exit(main())
