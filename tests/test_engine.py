"""training.engine, the machinery both trainers share: RNG round trip, the EMA against diffusers' EMAModel (values and
state dicts both ways), the LR schedules against diffusers' get_scheduler, checkpoints (atomic, format-checked) and a
toy run resumed from a checkpoint that equals the uninterrupted one bit for bit."""

from __future__ import annotations

import ast
import json
import random
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from training.engine import (
    EMA, SCHEDULES, MetricsLog, load_checkpoint, lr_lambda, lr_schedule, restore_training_state, rng_state,
    save_checkpoint, seed_everything, set_rng_state, training_state, truncate_jsonl,
)

pytestmark = pytest.mark.usefixtures("one_thread")


def _draws() -> tuple:
    return random.random(), float(np.random.rand()), torch.rand(3).tolist()


def test_rng_round_trip_restores_every_generator():
    seed_everything(3)
    st = rng_state()
    first = _draws()
    set_rng_state(st)
    assert _draws() == first  # python, numpy and torch replay
    set_rng_state({"torch": st["torch"]})  # an older VGGT checkpoint: torch only, the others untouched
    assert torch.rand(3).tolist() == first[2]
    if torch.cuda.is_available():
        set_rng_state(st)
        a = torch.rand(4, device="cuda")
        set_rng_state(st)
        torch.testing.assert_close(torch.rand(4, device="cuda"), a, rtol=0, atol=0)
    with pytest.raises(ValueError, match="rng state must be a mapping with at least 'torch'"):
        set_rng_state({"numpy": st["numpy"]})


def _params(seed: int = 0) -> list[nn.Parameter]:
    g = torch.Generator().manual_seed(seed)
    return [nn.Parameter(torch.randn(5, 3, generator=g)), nn.Parameter(torch.randn(7, generator=g))]


def _perturb(params: list[nn.Parameter], k: int) -> None:
    with torch.no_grad():
        for i, p in enumerate(params):
            p.add_(torch.sin(torch.arange(p.numel(), dtype=p.dtype).view_as(p) * (k + 1) + i) * 0.1)


@pytest.mark.parametrize("kw", [dict(decay=0.999, use_ema_warmup=True, power=0.75),  # train.py's EMA
                                dict(decay=0.9, use_ema_warmup=False), dict(decay=0.99, update_after_step=3, min_decay=0.1)])
def test_ema_matches_diffusers_and_loads_its_state(kw):
    EMAModel = pytest.importorskip("diffusers.training_utils").EMAModel
    params = _params()
    ours, ref = EMA(params, **kw), EMAModel(params, **kw)
    for k in range(30):
        _perturb(params, k)
        ours.step(params)
        ref.step(params)
        assert ours.cur_decay_value == ref.cur_decay_value and ours.optimization_step == ref.optimization_step
        for a, b in zip(ours.shadow_params, ref.shadow_params):
            torch.testing.assert_close(a, b, rtol=0, atol=0)  # bit for bit
    assert ours.shadow_params[0].abs().sum() > 0 and not torch.equal(ours.shadow_params[0], params[0].detach())
    # a diffusers state dict (what the DP checkpoints hold) loads into a fresh EMA; the next update agrees
    saved = {k: (v if k != "shadow_params" else [t.clone() for t in v]) for k, v in ref.state_dict().items()}
    fresh = EMA(_params(seed=9), decay=0.5)
    fresh.load_state_dict(saved)
    assert set(fresh.state_dict()) == set(saved) and fresh.decay == ref.decay and fresh.optimization_step == 30
    _perturb(params, 99)
    fresh.step(params)
    ref.step(params)
    for a, b in zip(fresh.shadow_params, ref.shadow_params):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    back = EMAModel(_params(seed=5))  # and ours loads into diffusers
    back.load_state_dict(fresh.state_dict())
    for a, b in zip(back.shadow_params, fresh.shadow_params):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_ema_store_copy_restore_and_bad_state():
    params = _params()
    ema = EMA(params, decay=0.9)
    for k in range(5):
        _perturb(params, k)
        ema.step(params)
    before = [p.detach().clone() for p in params]
    ema.store(params)
    ema.copy_to(params)
    for p, s in zip(params, ema.shadow_params):
        torch.testing.assert_close(p.detach(), s, rtol=0, atol=0)
    ema.restore(params)
    for p, b in zip(params, before):
        torch.testing.assert_close(p.detach(), b, rtol=0, atol=0)
    with pytest.raises(ValueError, match=r"shadow_params must hold 2 tensors; got 1"):
        ema.load_state_dict({"shadow_params": [torch.zeros(5, 3)]})
    with pytest.raises(ValueError, match=r"shadow_params\[1\] must have shape \(7,\); got \(8,\)"):
        ema.load_state_dict({"shadow_params": [torch.zeros(5, 3), torch.zeros(8)]})
    with pytest.raises(ValueError, match="AveragedModel"):
        ema.load_state_dict({"module.w": torch.zeros(1), "n_averaged": torch.tensor(3)})
    with pytest.raises(ValueError, match="parameters must be the 2 tracked parameters; got 1"):
        ema.step(params[:1])


@pytest.mark.parametrize("name", SCHEDULES)
@pytest.mark.parametrize("warmup,total", [(50, 300), (0, 120), (10, 10), (500, 2000)])
def test_lr_schedule_equals_diffusers(name, warmup, total):
    get_scheduler = pytest.importorskip("diffusers.optimization").get_scheduler
    opt_a = torch.optim.AdamW([nn.Parameter(torch.zeros(1))], lr=1e-3)
    opt_b = torch.optim.AdamW([nn.Parameter(torch.zeros(1))], lr=1e-3)
    ours = lr_schedule(opt_a, name, warmup, total)
    ref = get_scheduler(name, optimizer=opt_b, num_warmup_steps=warmup, num_training_steps=total)
    lrs_a, lrs_b = [ours.get_last_lr()[0]], [ref.get_last_lr()[0]]
    for _ in range(total):
        opt_a.step(), opt_b.step()
        ours.step(), ref.step()
        lrs_a.append(ours.get_last_lr()[0])
        lrs_b.append(ref.get_last_lr()[0])
    assert lrs_a == lrs_b  # exactly, every step of the run
    assert ours.state_dict() == ref.state_dict()  # so old checkpoints' scheduler states load unchanged
    ours.load_state_dict(ref.state_dict())


def test_lr_schedule_vggt_form_and_bad_names():
    f = lr_lambda("cosine", 10, 100, floor=1e-3, first_step_trains=True)  # the VGGT trainer's
    assert f(0) == pytest.approx(1e-3 + (1 - 1e-3) / 10) and f(9) == 1.0 and f(10) == 1.0
    assert f(100) == pytest.approx(1e-3) and f(55) == pytest.approx(1e-3 + (1 - 1e-3) * 0.5)
    assert all(f(t) >= f(t + 1) for t in range(10, 100))
    with pytest.raises(ValueError, match="optim.scheduler must be one of cosine, linear"):
        lr_lambda("cosine_with_restarts", 1, 10)
    with pytest.raises(ValueError, match="warmup_steps must be >= 0"):
        lr_lambda("cosine", -1, 10)


# ------------------------------------------------------------------------------------------- a toy run

FMT = "toy-checkpoint/1"
N, BS, STEPS = 20, 4, 13  # 5 batches per epoch: the run crosses two epoch boundaries


class Toy(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(3, 16), nn.Tanh(), nn.Dropout(0.2), nn.Linear(16, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def _toy_run(out: Path, stop_after: int | None = None, resume: bool = False, save_freq: int = 4) -> dict:
    """Exact-resume loop on the engine: the data order is a function of (seed, epoch); dropout, the noise and
    the python/numpy draws come from the global generators the checkpoint restores."""
    seed_everything(0 if not resume else 123)  # a resumed run must not depend on how the process was seeded
    g = torch.Generator().manual_seed(7)
    X, Y = torch.randn(N, 3, generator=g), torch.randn(N, 1, generator=g)
    model = Toy()
    params = list(model.parameters())
    opt = torch.optim.AdamW(params, lr=1e-2)
    sched = lr_schedule(opt, "cosine", 3, STEPS)
    ema = EMA(params, decay=0.9, use_ema_warmup=True, power=0.75)
    metrics, ckpt = MetricsLog(out / "metrics.jsonl"), out / "last.pt"
    step = epoch = batch = 0
    if resume:
        ck = load_checkpoint(ckpt, FMT, "a toy checkpoint")
        model.load_state_dict(ck["model"])
        step, epoch, batch = restore_training_state(ck, opt, sched, ema)
    metrics.reset(step if resume else None)
    with metrics:
        while step < STEPS:
            if batch >= N // BS:
                epoch, batch = epoch + 1, 0
            perm = torch.randperm(N, generator=torch.Generator().manual_seed(1000 + epoch))
            idx = perm[batch * BS:(batch + 1) * BS]
            noise = 0.01 * torch.randn(BS, 1) + float(np.random.rand()) * 1e-3 + random.random() * 1e-3
            loss = ((model(X[idx]) - Y[idx] - noise) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            ema.step(params)
            step, batch = step + 1, batch + 1
            metrics.write({"step": step, "loss": float(loss.detach()), "lr": sched.get_last_lr()[0]})
            if step % save_freq == 0 or step == STEPS:
                save_checkpoint(ckpt, FMT, training_state(step, epoch, batch, model.state_dict(), opt, sched, ema), note="toy")
            if stop_after is not None and step == stop_after:
                break
    return {"model": model, "ema": ema, "metrics": (out / "metrics.jsonl").read_text()}


def test_toy_run_resumed_from_a_checkpoint_equals_the_uninterrupted_one(tmp_path):
    full = _toy_run(tmp_path / "full")
    _toy_run(tmp_path / "cut", stop_after=10)  # killed after step 10; the last checkpoint is step 8
    ck = load_checkpoint(tmp_path / "cut" / "last.pt", FMT)
    assert ck["step"] == 8 and ck["note"] == "toy" and {"epoch", "batch_in_epoch", "rng", "ema", "scheduler"} <= set(ck)
    assert len((tmp_path / "cut" / "metrics.jsonl").read_text().splitlines()) == 10  # lines 9, 10 replayed below
    res = _toy_run(tmp_path / "cut", resume=True)
    assert res["metrics"] == full["metrics"]  # losses and LRs, every step, as text
    for (k, a), b in zip(full["model"].state_dict().items(), res["model"].state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=k)
    for a, b in zip(full["ema"].shadow_params, res["ema"].shadow_params):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    losses = [json.loads(ln)["loss"] for ln in full["metrics"].splitlines()]
    assert len(losses) == STEPS and all(np.isfinite(losses)) and np.mean(losses[-3:]) < np.mean(losses[:3])


def test_checkpoint_write_is_atomic_and_the_reader_checks_the_format(tmp_path):
    path = tmp_path / "ck" / "last.pt"
    save_checkpoint(path, FMT, {"step": 1})
    before = path.read_bytes()

    class Boom:
        def __reduce__(self):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        save_checkpoint(path, FMT, {"step": 2}, extra=Boom())
    assert path.read_bytes() == before and load_checkpoint(path, FMT)["step"] == 1  # the previous file survives
    with pytest.raises(ValueError, match=r"is not a VGGT fine-tuning checkpoint \(expected format 'other/1'; got 'toy-checkpoint/1'\)"):
        load_checkpoint(path, "other/1", "a VGGT fine-tuning checkpoint")
    with pytest.raises(ValueError, match="checkpoint must be an existing file"):
        load_checkpoint(tmp_path / "missing.pt", FMT)
    (tmp_path / "junk.pt").write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match="junk.pt could not be read"):
        load_checkpoint(tmp_path / "junk.pt", FMT)


def test_metrics_log_reset_and_truncate(tmp_path):
    log = MetricsLog(tmp_path / "m.jsonl")
    with log:
        for s in range(1, 6):
            log.write({"step": s, "loss": 1.0 / s})
    truncate_jsonl(tmp_path / "m.jsonl", 3)
    assert [json.loads(ln)["step"] for ln in (tmp_path / "m.jsonl").read_text().splitlines()] == [1, 2, 3]
    log.reset(2)
    assert len((tmp_path / "m.jsonl").read_text().splitlines()) == 2
    log.reset(None)  # a fresh run
    assert not (tmp_path / "m.jsonl").exists()
    off = MetricsLog(tmp_path / "rank1.jsonl", active=False)  # DDP ranks other than 0
    with off:
        off.write({"step": 1})
    assert not (tmp_path / "rank1.jsonl").exists()


def test_the_engine_needs_only_torch_numpy_and_argus():
    src = (Path(__file__).resolve().parents[1] / "training" / "engine.py").read_text()
    mods = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Import):
            mods |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module.split(".")[0])
    assert mods <= {"__future__", "json", "math", "random", "collections", "pathlib", "typing", "numpy", "torch", "argus"}, mods
