"""Closed-loop evaluation of trained heads on the benchmark (``eval.py`` and periodic eval in training).

Runs :func:`argus_bench.evaluate.evaluate_policy` (five camera regions x K object configurations)
on a policy rebuilt from a checkpoint, with its EMA weights, and writes the paper-style table
(successes out of K per region, mean +- standard error) as ``results.json`` / ``results.md`` plus
videos (input views, and the canonical view for ``preprocess=argus``).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from torch import nn

from argus.schema import is_depth_key
from policies.preprocess import ArgusPreprocess
from runner.checkpoint import atomic_write_text, code_version, config_hash, load_checkpoint, policy_from_checkpoint
from runner.distributed import available_cores, resolve_device

log = logging.getLogger("argus.eval")





def load_policy(checkpoint: str | Path, device: str | torch.device = "cpu", use_ema: bool = True) -> tuple[nn.Module, dict]:
    """Policy from a training checkpoint (:func:`runner.checkpoint.policy_from_checkpoint`: its stored config through
    its policy class), EMA weights by default, in eval mode; and the checkpoint dict."""
    ckpt = load_checkpoint(checkpoint, map_location="cpu")
    policy = policy_from_checkpoint(ckpt, checkpoint, use_ema)
    return policy.to(device).eval(), ckpt


def trained_dims(policy: nn.Module) -> tuple[int, int, tuple[int, int]]:
    """``(state_dim, action_dim, (H, W))`` a head was trained with: its config's features (the camera images' size)."""
    return policy.config.dims(list(policy.preprocess.cameras))


def override_sampler(policy: nn.Module, scheduler: str | None, steps: int | None, checkpoint: str | Path) -> dict | None:
    """Score a 3D Diffuser Actor checkpoint with another sampler (``scheduler`` DDPM|DDIM, ``steps``; ``None`` keeps
    the trained config's). Returns the sampler in use (for the results file), ``None`` for heads without one."""
    if not hasattr(policy, "set_sampler"):
        if scheduler or steps:
            raise ValueError(f"sampler and inference_steps take a 3D Diffuser Actor checkpoint; {str(checkpoint)!r} "
                             f"holds a {type(policy).__name__}")
        return None
    if scheduler or steps:
        policy.set_sampler(scheduler or policy.config.inference_scheduler, steps or policy.config.num_inference_steps)
    return {"scheduler": policy.config.inference_scheduler, "steps": policy.config.num_inference_steps,
            "clip_sample": bool(policy.config.clip_sample)}


def canonical_view_fn(policy: nn.Module):
    """For ARGUS heads: observation batch -> canonical images ``[B, 3, h, w]`` (for the evaluation videos)."""
    pre = getattr(policy, "preprocess", None)
    if not isinstance(pre, ArgusPreprocess):
        return None
    from policies.common import obs_to_batch

    def view(obs: Mapping[str, Any]) -> torch.Tensor:
        dev = next(policy.parameters()).device
        b = {k: v[:, None] for k, v in obs_to_batch(obs, dev).items()}
        return pre(b)["views"][:, 0, 0, :3]

    return view


def run_benchmark(policy: nn.Module, env_cfg: Mapping[str, Any], image_size: int, out_dir: str | Path | None,
                  method: str, device: torch.device, progress: bool = True, meta: Mapping[str, Any] | None = None,
                  fault: Mapping[str, Any] | None = None):
    """One :func:`argus_bench.evaluate.evaluate_policy` run from an ``env`` config node.

    ``image_size``: the training images' size (the checkpoint's); ``env.image_size`` overrides it.
    ``fault``: a ``configs/fault/<name>.yaml`` node (:func:`argus_bench.faults.fault_from_config`; None: none).
    """
    try:
        from argus_bench.evaluate import evaluate_policy
        from argus_bench.faults import fault_from_config
    except ImportError as e:  # pragma: no cover - the benchmark ships with the package
        raise ValueError(f"closed-loop evaluation needs the MuJoCo benchmark (argus.bench): {e}") from None
    return evaluate_policy(
        policy, str(env_cfg["task"]), regions=list(env_cfg["regions"]), episodes_per_region=int(env_cfg["episodes_per_region"]),
        seed=int(env_cfg["seed"]), image_size=int(image_size if env_cfg.get("image_size") is None else env_cfg["image_size"]),
        max_steps=env_cfg.get("max_steps"), method=method, canonical_view=canonical_view_fn(policy), out_dir=out_dir,
        videos_per_region=int(env_cfg.get("videos_per_region", 1)), device=device, progress=progress,
        num_envs=env_cfg.get("num_envs"), meta={"machine": machine(), "software": software(), **portable_meta(meta or {}, out_dir)},
        fault=fault_from_config(fault),  # fault hook: cfg.fault -> what the policy receives
        layouts=str(env_cfg.get("layouts") or "shared"),  # protocol hook: the layout family (argus_bench.evaluate.LAYOUTS)
    )


def portable_meta(meta: Mapping[str, Any], out_dir: str | Path | None) -> dict[str, Any]:
    """``meta`` with its paths (``checkpoint``, ``policy_path``, ``train_dataset.root``) as results files record
    them (:func:`argus_bench.evaluate.portable_path`: relative to the repository, else to the run folder
    ``out_dir/..``; never absolute)."""
    from argus_bench.evaluate import portable_path

    run_dir = Path(out_dir).parent if out_dir is not None else None
    m = dict(meta)
    for k in ("checkpoint", "policy_path"):
        if m.get(k):
            m[k] = portable_path(m[k], run_dir)
    ds = m.get("train_dataset")
    if isinstance(ds, Mapping) and ds.get("root"):
        m["train_dataset"] = {**ds, "root": portable_path(ds["root"], run_dir)}
    return m


def evaluate_expert(cfg: Mapping[str, Any]):
    """``eval.py expert=true``: the scripted expert through the same batched loop and table."""
    from argus_bench import make_env  # the task's benchmark: the tabletop or Meta-World
    from argus_bench.evaluate import MAX_ENVS, ExpertPolicy, check_plan
    from argus_bench.faults import fault_from_config

    env_cfg = cfg["env"]
    layouts = str(env_cfg.get("layouts") or "shared")
    check_plan(list(env_cfg["regions"]), int(env_cfg["episodes_per_region"]), int(env_cfg["seed"]), env_cfg.get("max_steps"), layouts)
    n = int(env_cfg.get("num_envs") or min(MAX_ENVS, len(env_cfg["regions"]) * int(env_cfg["episodes_per_region"])))
    size = 128 if env_cfg.get("image_size") is None else int(env_cfg["image_size"])
    envs = [make_env(str(env_cfg["task"]), image_size=size) for _ in range(n)]
    try:
        from argus_bench.evaluate import evaluate_policy

        return evaluate_policy(
            ExpertPolicy(envs), str(env_cfg["task"]), regions=list(env_cfg["regions"]),
            episodes_per_region=int(env_cfg["episodes_per_region"]), seed=int(env_cfg["seed"]),
            max_steps=env_cfg.get("max_steps"), method=str(cfg.get("method") or "expert"), out_dir=cfg["out_dir"],
            videos_per_region=int(env_cfg.get("videos_per_region", 1)), env=envs, progress=bool(cfg.get("progress", True)),
            meta={"machine": machine(), "software": software(), "eval_seed": int(env_cfg["seed"])}, layouts=layouts,
            fault=fault_from_config(cfg.get("fault")))
    finally:
        for e in envs:
            e.close()


def check_config_json(path: Path) -> None:
    """ValueError naming ``path`` when it is not a JSON object with a policy ``type`` (an empty or torn file)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"policy config {path} is not valid JSON ({e}): re-export the policy "
                         f"(train.py writes <run>/pretrained_model, lerobot-train <run>/checkpoints/<step>/pretrained_model)") from None
    if not isinstance(data, dict) or "type" not in data:
        raise ValueError(f"policy config {path} must be a JSON object with the policy's 'type' (e.g. argus_dp); "
                         f"got {type(data).__name__}{' without type' if isinstance(data, dict) else ''}")


class LeRobotPolicy:
    """A LeRobot ``PreTrainedPolicy`` with its pre/post-processors, as ``evaluate_policy`` calls a policy.

    Loads the project's own heads (``argus_dp`` / ``argus_dda``: train.py's ``<run>/pretrained_model`` or
    lerobot-train's) and any other LeRobot policy. Benchmark observations are already LeRobot batches;
    depth maps are converted to the unit the policy's pipeline expects (``config.depth_unit``, LeRobot's
    default "mm"), and the pre-processor keeps the per-episode ``camera.*`` calibration
    (:func:`policies.lerobot_pipeline.load_pre_post_processors`). The project's heads draw each episode's noise
    from its own seed (``reset(seeds)``), as for checkpoints; other policies from the global RNG.
    """

    def __init__(self, path: str | Path, device: str | torch.device = "cpu") -> None:
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class
        from lerobot.utils.import_utils import register_third_party_plugins

        from policies.base import ArgusPolicyMixin
        from policies.lerobot_pipeline import load_pre_post_processors

        register_third_party_plugins()  # lerobot_policy_* distributions (lerobot_policy_argus: argus_dp, argus_dda)
        path = Path(path)
        if not (path / "config.json").is_file():
            raise ValueError(f"policy_path must be a LeRobot pretrained_model directory (config.json, model.safetensors); got {str(path)!r}")
        check_config_json(path / "config.json")
        cfg = PreTrainedConfig.from_pretrained(path)
        cfg.device = str(device)
        self.policy = get_policy_class(cfg.type).from_pretrained(path, config=cfg).eval()
        self.native = isinstance(self.policy, ArgusPolicyMixin)
        overrides: dict[str, Any] = {"device_processor": {"device": str(device)}}
        if self.native:  # the benchmark's depth is in metres already: no round trip through mm
            overrides["argus_depth_to_metres"] = {"depth_unit": "m"}
        self.pre, self.post = load_pre_post_processors(cfg, path, preprocessor_overrides=overrides)
        self.depth_scale = 1000.0 if not self.native and getattr(cfg, "depth_unit", "mm") == "mm" else 1.0
        self.config = cfg

    def reset(self, seeds: list[int] | None = None) -> None:
        if self.native:
            self.policy.reset(seeds)
            return
        self.policy.reset()
        if seeds is not None:  # LeRobot policies sample from the global RNG: seed it from the wave's episodes
            torch.manual_seed(int(np.random.SeedSequence([int(x) for x in seeds]).generate_state(1)[0]))

    @torch.no_grad()
    def select_action(self, observation: Mapping[str, Any]) -> torch.Tensor:
        obs = dict(observation)
        for k in [k for k in obs if is_depth_key(k)]:
            obs[k] = obs[k] * self.depth_scale
        return self.post(self.policy.select_action(self.pre(obs)))


def evaluate_lerobot(cfg: Mapping[str, Any]):
    """``eval.py policy_path=<pretrained_model>``: a LeRobot policy (lerobot-train's output) in the benchmark."""
    device = resolve_device(str(cfg["device"]))
    policy = LeRobotPolicy(cfg["policy_path"], device)
    cams = [k for k in policy.config.input_features if k.startswith("observation.images.") and not k.endswith(".canonical")]
    if not cams:
        raise ValueError(f"policy_path {cfg['policy_path']}: the policy takes no raw camera (observation.images.cam0/cam1) "
                         f"the benchmark can render; its inputs are {sorted(policy.config.input_features)}")
    size = policy.config.input_features[cams[0]].shape[-1]
    return run_benchmark(policy, cfg["env"], int(size), cfg["out_dir"], str(cfg.get("method") or policy.config.type), device,
                         bool(cfg.get("progress", True)), {"policy_path": str(cfg["policy_path"]), "eval_seed": int(cfg["env"]["seed"])},
                         cfg.get("fault"))


def evaluate_checkpoint(cfg: Mapping[str, Any]):
    """``eval.py``: checkpoint (or ``expert=true``, or a LeRobot ``policy_path``) -> benchmark table in ``cfg.out_dir``."""
    if cfg.get("expert"):
        return evaluate_expert(cfg)
    if cfg.get("policy_path"):
        if cfg.get("checkpoint"):
            raise ValueError(f"give checkpoint= (this project's) or policy_path= (LeRobot's), not both; got "
                             f"{cfg['checkpoint']} and {cfg['policy_path']}")
        return evaluate_lerobot(cfg)
    if not cfg.get("checkpoint"):
        raise ValueError("checkpoint must be given (checkpoint=<run>/checkpoints/last.pt), or expert=true; got none")
    device = resolve_device(str(cfg["device"]))
    policy, ckpt = load_policy(cfg["checkpoint"], device, bool(cfg["use_ema"]))
    steps = cfg.get("inference_steps")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise ValueError(f"inference_steps must be a positive integer; got {steps!r}")
    sampler = override_sampler(policy, cfg.get("sampler"), steps, cfg["checkpoint"])
    state_dim, action_dim, image_size = trained_dims(policy)
    train_cfg = ckpt.get("config", {})
    cfg = {**cfg, "env": checkpoint_env(cfg["env"], train_cfg)}
    want = benchmark_dims(str(cfg["env"]["task"]))
    if (state_dim, action_dim) != want:
        raise ValueError(
            f"checkpoint {cfg['checkpoint']} has state/action dims {state_dim}/{action_dim}; the benchmark "
            f"of {cfg['env']['task']!r} uses {want[0]}/{want[1]}: train it on that benchmark's dataset (dataset=tabletop / "
            "dataset=metaworld)"
        )
    method = cfg.get("method") or train_cfg.get("task_name") or "policy"
    log.info("evaluating %s (step %d) on %s", cfg["checkpoint"], ckpt["step"], cfg["env"]["task"])
    meta = {"checkpoint": str(cfg["checkpoint"]), "step": int(ckpt["step"]), "train_seconds": ckpt.get("train_seconds"),
            "commit": ckpt.get("commit"), "dirty": ckpt.get("dirty"), "eval_commit": code_version(),
            "passes": (ckpt["samples_seen"] / ckpt["dataset_frames"]) if ckpt.get("dataset_frames") else None,
            "config_hash": ckpt.get("config_hash") or (config_hash(train_cfg) if train_cfg else None),
            "train_task": train_cfg.get("task_name"), "train_seed": train_cfg.get("seed"),
            "train_dataset": {k: (train_cfg.get("dataset") or {}).get(k) for k in ("task", "regime", "root")},
            "train_demos": (((train_cfg.get("dataset") or {}).get("generate")) or {}).get("episodes"),
            "eval_seed": int(cfg["env"]["seed"])}
    if sampler is not None:
        meta["sampler"] = sampler
    return run_benchmark(policy, cfg["env"], int(image_size[0]), cfg["out_dir"], method, device,
                         bool(cfg.get("progress", True)), meta, cfg.get("fault"))


def checkpoint_env(env_cfg: Mapping[str, Any], train_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The env config a checkpoint is evaluated in: ``env_cfg``, on the checkpoint's training task when
    ``env.task`` names another benchmark's task (eval.py's default env is the tabletop's), so that
    ``eval.py checkpoint=<a Meta-World run>`` evaluates on Meta-World."""
    from argus_bench import BENCHMARK_TASKS, benchmark_of

    env = dict(env_cfg)
    train_task = str((train_cfg.get("dataset") or {}).get("task") or "")
    known = {t for tasks in BENCHMARK_TASKS.values() for t in tasks}
    if train_task in known and str(env["task"]) in known and benchmark_of(train_task) != benchmark_of(str(env["task"])):
        log.info("env.task %s is not on the checkpoint's benchmark: evaluating on its training task %s", env["task"], train_task)
        env["task"] = train_task
    return env


def benchmark_dims(task: str) -> tuple[int, int]:
    """(state, action) dimensions of a benchmark task's env (tabletop 5/5, Meta-World 4/4)."""
    from argus_bench import benchmark_of

    if benchmark_of(task) == "metaworld":
        from argus_bench.metaworld.env import ACTION_NAMES, STATE_NAMES
    else:
        from argus_bench.tabletop.env import ACTION_NAMES, STATE_NAMES
    return len(STATE_NAMES), len(ACTION_NAMES)


@contextmanager
def exclusive(lock: str | Path | None) -> Iterator[None]:
    """Hold an exclusive lock on the file ``lock`` (created if missing; ``None``: no lock) for the block.

    Final evaluations of cells trained side by side take turns through it: one Meta-World evaluation (60
    environments) takes most of a small machine's memory, and two at once stalled it (``docs/metaworld.md``).
    The kernel releases the lock when its holder exits, so a crashed evaluation never blocks the next.
    """
    if lock is None:
        yield
        return
    import fcntl

    path = Path(lock)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        t0 = time.perf_counter()
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("waiting for %s (another final evaluation holds it)", path)
            fcntl.flock(f, fcntl.LOCK_EX)
            log.info("got %s after %.1f min", path, (time.perf_counter() - t0) / 60)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@dataclass(frozen=True)
class FinalEval:
    """The ``final_eval`` of a training run: ``env`` (the run's env node with ``final_eval``'s regions, episodes, seed
    and layouts), the ``method`` name, ``device``, ``progress``, the ``fault`` node, the ``lock`` file evaluations
    take turns through, an extra ``results_file`` and the ``recipe`` train.py was composed from (study.protocol)."""

    env: dict[str, Any]
    method: str = "policy"
    device: str = "auto"
    progress: bool = True
    fault: dict[str, Any] | None = None
    lock: str | None = None
    results_file: str | None = None
    recipe: Any = None

    @classmethod
    def from_config(cls, cfg: Any) -> FinalEval:
        """From a composed train config (``final_eval``, ``env``, ``method`` / ``task_name``, ``device``, ``progress``)."""
        # a DictConfig is a Mapping too: convert it whole, or nested nodes (the recipe) stay DictConfigs JSON cannot write
        c = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
        fe = c["final_eval"]
        env = {**c["env"], **{k: fe[k] for k in ("regions", "episodes_per_region", "seed", "layouts") if fe.get(k) is not None}}
        return cls(env=env, method=c.get("method") or c.get("task_name") or "policy", device=c.get("device", "auto"),
                   progress=bool(c.get("progress", True)), fault=fe.get("fault"), lock=fe.get("lock"),
                   results_file=fe.get("results_file"), recipe=fe.get("recipe"))


def final_evaluation(fe: FinalEval, checkpoint: str | Path, out_dir: str | Path):
    """A training run's final evaluation: ``eval.py checkpoint=<last.pt>`` with the :class:`FinalEval` settings.

    Writes ``results.json`` to ``out_dir``, and to ``fe.results_file`` when given (the study passes its cell's file).
    """
    with exclusive(fe.lock):
        res = evaluate_checkpoint({"checkpoint": str(checkpoint), "env": fe.env, "device": fe.device, "use_ema": True,
                                   "method": fe.method, "out_dir": str(out_dir), "progress": fe.progress, "fault": fe.fault})
    if fe.recipe is not None:  # protocol hook: what train.py was composed from (train.py's recipe_record)
        res.timing["recipe"] = fe.recipe
    if fe.results_file is not None:
        log.info("results written to %s", atomic_write_text(res.to_json(), fe.results_file))
    log.info("final evaluation: %s", res.to_markdown().splitlines()[-1])
    return res


def software() -> dict[str, str]:
    """Versions of what simulates, trains and reads the data (results move with them: MuJoCo's physics changes
    the demonstrations and the evaluation episodes themselves)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("torch", "mujoco", "metaworld", "lerobot"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            pass
    return out


def machine() -> str:
    """What ran this: CPU cores and model, or the GPU (for the results files)."""
    import platform

    if torch.cuda.is_available():
        return f"cuda: {torch.cuda.get_device_name(0)}"
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"cpu: {available_cores()} cores, {cpu}"


def evaluate_during_training(policy: nn.Module, ema: Any, params: list, env_cfg: Mapping[str, Any], method: str,
                             out_dir: Path) -> dict[str, float]:
    """Evaluate the EMA weights mid-training at the training images' size (as ``eval.py`` does);
    restores the training weights afterwards."""
    device = next(policy.parameters()).device
    if ema is not None:
        ema.store(params)
        ema.copy_to(params)
    try:
        policy.eval()
        res = run_benchmark(policy, env_cfg, int(trained_dims(policy)[2][0]), out_dir, method, device, progress=False)
    finally:
        if ema is not None:
            ema.restore(params)
        policy.reset()
    return {"success_mean": float(res.mean()), "success_stderr": float(res.stderr()),
            **{f"success_{r}": float(v) for r, v in res.successes.items()}}
