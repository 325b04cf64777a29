"""Closed-loop evaluation over the five camera regions, in the paper's table layout.

A policy is any object with ``reset()`` and ``select_action(observation) -> action`` (LeRobot
style). Environments step together, so ``observation`` has the dataset's keys as torch tensors
with a batch dim B (one row per environment):

- ``observation.images.cam{0,1}``: float32 ``[B, 3, H, W]`` in [0, 1]
- ``observation.depth.cam{0,1}``: float32 ``[B, 1, H, W]`` metres, 0 = no measurement
- ``observation.state``: float32 ``[B, S]`` (S = 5 on the tabletop, 4 on Meta-World)
- ``camera.cam{0,1}.T_world_cam``: float32 ``[B, 16]``; ``camera.cam{0,1}.K``: float32 ``[B, 9]``
- ``task``: a list of B task strings

and the action is ``[B, A]`` (tensor or array; ``[A]`` when B = 1), the benchmark's action: on the
tabletop (A = 5) ee target x, y, z, yaw, gripper; on Meta-World (A = 4) hand target x, y, z, grab effort.
Any benchmark env with the tabletop's surface (``task_name``, ``max_episode_steps``, ``instruction``,
``task.is_success()``, ``camera_poses``, ``reset(options={"cameras", "object_seed", "camera_seed"})``) runs
here; :func:`argus_bench.make_env` builds the task's.

For every region (a)-(e) and every object configuration k < K the environment is reset with an
object layout and a camera pair drawn from the region (:func:`eval_seeds`: in the ``shared`` family,
the default, layout k is the same in every region; in the protocol's ``sealed`` family each region has
its own); seeds are disjoint from the training demonstrations', so evaluation cameras are never
training cameras.
``policy.reset()`` (or ``policy.reset(seeds=[...])``, one seed per row) is called right after the
environments of a wave are reset.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from argus.io import atomic_write_text
from argus.schema import IMAGE_PREFIX, image_key, is_depth_key

from argus_bench.tabletop.cameras import REGIONS
from argus_bench import make_env
from argus_bench.cameras import CAMERA_NAMES
from argus_bench.env import BenchmarkEnv
from argus_bench.faults import Fault

EVAL_CAMERAS = ("fixed", *REGIONS)
"""What ``regions`` may name: the five regions, and ``fixed`` (the fixed regime's own two training
cameras, a diagnostic: success there minus success in (a) is what the small viewpoint change costs)."""

REPO = Path(__file__).resolve().parents[1]
"""The checkout this package runs from (paths inside it are recorded relative to it)."""

MAX_ENVS = 50
"""Default cap on environments stepping together in :func:`evaluate_policy`."""

EVAL_TAG = 104729
"""Mixed into evaluation seeds so they never coincide with the demonstrations' seeds."""

SEALED_TAG = 1299709
"""Mixed into the sealed family's seeds (:func:`eval_seeds`): a stream apart from the shared family's and the demonstrations'."""

LAYOUTS = ("shared", "sealed")
"""Layout families :func:`eval_seeds` draws from. ``shared``: the families every cell before the protocol was scored on
(``seed`` 0 = the reported layouts, 1 = validation), one object layout k reused in every region. ``sealed``: the
protocol's, an object layout of its own per (region, k), from a stream no earlier result or demonstration touched."""

SEALED_EPISODES = 30
"""Layouts per region of a protocol cell's final evaluation (the sealed family)."""


def check_plan(regions: Sequence[str], episodes_per_region: int, seed: int, max_steps: int | None = None,
               layouts: str = "shared") -> None:
    """The evaluation plan's arguments, checked before any environment is built (``ValueError`` naming the first
    that is wrong)."""
    if layouts not in LAYOUTS:
        raise ValueError(f"layouts must be one of {list(LAYOUTS)}; got {layouts!r}")
    unknown = [r for r in regions if r not in EVAL_CAMERAS]
    if unknown or not regions:
        raise ValueError(f"regions must be a non-empty subset of {list(EVAL_CAMERAS)}; got {list(regions)}")
    if episodes_per_region < 1:
        raise ValueError(f"episodes_per_region must be >= 1; got {episodes_per_region}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0 (it seeds numpy's SeedSequence); got {seed}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps must be >= 1 or None (the task's step limit); got {max_steps}")


def eval_seeds(seed: int, region: str, k: int, layouts: str = "shared") -> tuple[int, int]:
    """(object_seed, camera_seed) of evaluation episode k in ``region`` of the layout family ``layouts``
    (:data:`LAYOUTS`).

    ``shared``: the object seed ignores the region (layout k is the same in every region; the results before the
    protocol). ``sealed``: both seeds depend on (region, k), drawn under :data:`SEALED_TAG` (``seed`` still picks a
    family within it), so no region repeats another's layouts and none is a shared family's or a demonstration's.
    """
    if layouts == "shared":
        obj = int(np.random.SeedSequence([int(seed), EVAL_TAG, int(k)]).generate_state(1)[0])
        cam = int(np.random.SeedSequence([int(seed), EVAL_TAG, int(k), *map(ord, region)]).generate_state(1)[0])
        return obj, cam
    if layouts != "sealed":
        raise ValueError(f"layouts must be one of {list(LAYOUTS)}; got {layouts!r}")
    # role 1 = objects, 2 = cameras: the two streams of one episode never coincide
    obj = int(np.random.SeedSequence([int(seed), SEALED_TAG, 1, int(k), *map(ord, region)]).generate_state(1)[0])
    cam = int(np.random.SeedSequence([int(seed), SEALED_TAG, 2, int(k), *map(ord, region)]).generate_state(1)[0])
    return obj, cam


def to_policy_observation(
    obs: dict[str, np.ndarray] | Sequence[dict[str, np.ndarray]], task: str, device: str | torch.device = "cpu"
) -> dict[str, Any]:
    """Env observation(s) (numpy, unbatched) -> a LeRobot-style batch (see the module docstring).

    One observation gives a batch of 1; a list of B observations (B environments stepping
    together) gives a batch of B, rows in list order.
    """
    many = [obs] if isinstance(obs, dict) else list(obs)
    out: dict[str, Any] = {}
    for k in many[0]:
        t = torch.from_numpy(np.stack([np.ascontiguousarray(o[k]) for o in many]))
        if k.startswith(IMAGE_PREFIX):
            t = t.permute(0, 3, 1, 2).float().div_(255.0)
        elif is_depth_key(k):
            t = t[:, None]
        out[k] = t.to(device)
    out["task"] = [task] * len(many)
    return out


def _actions_to_numpy(action: Any, n: int, dim: int = 5) -> np.ndarray:
    """A policy's answer for ``n`` environments -> ``[n, dim]`` float32."""
    if isinstance(action, torch.Tensor):
        action = action.detach().to("cpu", torch.float32).numpy()
    a = np.asarray(action, dtype=np.float32)
    if a.ndim == 1 and n == 1:
        a = a[None]
    if a.shape != (n, dim):
        raise ValueError(
            f"select_action must return [{n}, {dim}] for {n} environment(s) ([{dim}] is accepted for one), the env's action; "
            f"got shape {tuple(np.shape(action))}"
        )
    return a


def _to_uint8_image(img: Any) -> np.ndarray:
    if isinstance(img, torch.Tensor):
        img = img.detach().to("cpu", torch.float32)
        while img.ndim > 3:
            img = img[0]
        if img.shape[0] in (1, 3) and img.shape[-1] not in (1, 3):
            img = img.permute(1, 2, 0)
        img = img.numpy()
    a = np.asarray(img)
    if a.dtype != np.uint8:
        a = (np.clip(a, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[-1] == 1:
        a = np.repeat(a, 3, axis=-1)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"canonical_view must return an image [H, W, 3] / [3, H, W]; got shape {a.shape}")
    return a


def _fit_height(img: np.ndarray, h: int) -> np.ndarray:
    if img.shape[0] == h:
        return img
    from PIL import Image

    w = max(1, round(img.shape[1] * h / img.shape[0]))
    return np.asarray(Image.fromarray(img).resize((w, h), Image.BILINEAR))


def portable_path(path: str | Path, run_dir: str | Path | None = None) -> str:
    """``path`` as a results file records it: never absolute (another machine's layout means nothing).

    Relative to the repository when it lies inside it (the study's runs and data:
    ``outputs/study/<task>/<regime>/<method>/seed0/checkpoints/last.pt``, ``data/bench_...``), else
    relative to ``run_dir`` (default: the working directory), with ``..`` where it lies outside it
    (``final_eval`` of a run elsewhere: ``eval_final/videos/pick_place_a_0.mp4``, ``checkpoints/last.pt``).
    A relative ``path`` is taken from the working directory. POSIX separators.
    """
    p = Path(os.path.abspath(path))
    if (REPO / "pyproject.toml").is_file() and p.is_relative_to(REPO):
        return p.relative_to(REPO).as_posix()
    return Path(os.path.relpath(p, os.path.abspath(run_dir if run_dir is not None else "."))).as_posix()


def write_video(path: Path, frames: list[np.ndarray], fps: int = 10) -> Path:
    """MP4 (H.264 through PyAV) of uint8 frames ``[H, W, 3]``; GIF if no H.264 encoder is available."""
    arr = np.stack(frames)
    h, w = arr.shape[1:3]
    arr = np.pad(arr, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)))  # yuv420p needs even sizes
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        import imageio.v3 as iio

        iio.imwrite(path.with_suffix(".mp4"), arr, plugin="pyav", codec="libx264", fps=fps)
        return path.with_suffix(".mp4")
    except Exception:  # noqa: BLE001 - fall back to a GIF
        from PIL import Image

        ims = [Image.fromarray(f) for f in arr]
        gif = path.with_suffix(".gif")
        ims[0].save(gif, save_all=True, append_images=ims[1:], duration=int(1000 / fps), loop=0)
        return gif


@dataclass
class EvalResult:
    """Per-region success counts of one policy on one task."""

    task: str
    method: str
    episodes_per_region: int
    successes: dict[str, int]
    episodes: list[dict[str, Any]] = field(default_factory=list)
    videos: list[str] = field(default_factory=list)
    timing: dict[str, Any] = field(default_factory=dict)
    layouts: str = "shared"  # the layout family (:data:`LAYOUTS`); files written before it existed hold the shared one
    fault: dict[str, Any] = field(default_factory=lambda: {"name": "none", "level": 0, "severity": None})
    """The fault the policy met (:mod:`argus_bench.faults`): ``name``, ``level`` (k, 0 = none) and ``severity``
    (entry k of the fault's levels)."""

    @property
    def regions(self) -> list[str]:
        return list(self.successes)

    def rates(self) -> dict[str, float]:
        """Success rate per region, in percent."""
        return {r: 100.0 * s / self.episodes_per_region for r, s in self.successes.items()}

    def _region_rates(self) -> list[float]:
        # the paper's mean is over the camera regions; ``fixed`` (training cameras) is a diagnostic beside them
        rates = self.rates()
        regions = [r for r in rates if r in REGIONS]
        return [rates[r] for r in (regions or list(rates))]

    def mean(self) -> float:
        """Mean success rate over the regions (a)-(e) evaluated (percent); ``fixed`` alone if only it was."""
        return float(np.mean(self._region_rates()))

    def stderr(self) -> float:
        """Standard error of the mean over regions (percent): sample std (ddof=1) / sqrt(#regions)."""
        r = np.array(self._region_rates())
        return float(r.std(ddof=1) / math.sqrt(len(r))) if len(r) > 1 else 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["rates"] = self.rates()
        d["mean"] = self.mean()
        d["stderr"] = self.stderr()
        return d

    def to_json(self, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    def to_markdown(self) -> str:
        return markdown_table([self])

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EvalResult:
        """Inverse of :meth:`to_dict` (derived fields are recomputed, not read)."""
        keys = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in keys})

    @classmethod
    def load(cls, path: str | Path) -> EvalResult:
        """An ``EvalResult`` from a ``results.json`` (e.g. one committed under ``results/``)."""
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, ValueError, TypeError) as e:
            raise ValueError(f"path must be a results.json written by evaluate_policy; got {str(path)!r} ({e})") from None


def markdown_table(results: Sequence[EvalResult]) -> str:
    """The paper's table: one row per method, successes per region (x/K) and mean +- s.e. (%)."""
    if not results:
        raise ValueError("results must hold at least one EvalResult; got none")
    regions = [r for r in EVAL_CAMERAS if any(r in res.successes for res in results)]
    head = "| Method | " + " | ".join(f"({r})" for r in regions) + " | Mean ± SE (%, regions) |"
    sep = "|---|" + "---:|" * len(regions) + "---:|"
    rows = [head, sep]
    for res in results:
        cells = [f"{res.successes[r]}/{res.episodes_per_region}" if r in res.successes else "–" for r in regions]
        rows.append(
            f"| {res.method} ({res.task}) | " + " | ".join(cells) + f" | {res.mean():.1f} ± {res.stderr():.1f} |"
        )
    return "\n".join(rows)


def _rows_to_uint8(img: Any, n: int) -> list[np.ndarray]:
    """``canonical_view`` output for ``n`` rows (``[n, 3, h, w]``, or one image when n == 1) -> n uint8 images."""
    if isinstance(img, torch.Tensor) and img.ndim == 4:
        if img.shape[0] != n:
            raise ValueError(f"canonical_view must return [{n}, 3, H, W] for {n} environments; got {list(img.shape)}")
        return [_to_uint8_image(x) for x in img]
    if n != 1:
        raise ValueError(f"canonical_view must return [{n}, 3, H, W] for {n} environments; got one image")
    return [_to_uint8_image(img)]


def _reset_policy(policy: Any, seeds: list[int]) -> None:
    """``policy.reset(seeds=...)`` when the policy takes per-row seeds (its sampling noise then depends
    on the episode only, not on which other episodes share the batch), else ``policy.reset()``."""
    try:
        params = inspect.signature(policy.reset).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins
        params = {}
    if "seeds" in params:
        policy.reset(seeds=seeds)
    else:
        policy.reset()


def evaluate_policy(
    policy: Any,
    task: str,
    *,
    regions: Sequence[str] = tuple(REGIONS),
    episodes_per_region: int = 10,
    seed: int = 0,
    image_size: int = 128,
    max_steps: int | None = None,
    method: str = "policy",
    canonical_view: Callable[[dict[str, Any]], Any] | None = None,
    out_dir: str | Path | None = None,
    videos_per_region: int = 1,
    device: str | torch.device = "cpu",
    env: BenchmarkEnv | Sequence[BenchmarkEnv] | None = None,
    num_envs: int | None = None,
    progress: bool = True,
    meta: dict[str, Any] | None = None,
    fault: Fault | None = None,
    layouts: str = "shared",
) -> EvalResult:
    """Run ``policy`` over ``regions`` x ``episodes_per_region`` object configurations, batched.

    ``num_envs`` environments step together (default: every episode at once, at most
    ``MAX_ENVS``): one ``policy.select_action`` call per control step answers all of them, with a
    ``[B, ...]`` observation batch (rows = environments) and a ``[B, A]`` action (A: the env's, 5 on the
    tabletop, 4 on Meta-World). Episodes that
    end keep their row (their last observation; the action is discarded) until the wave ends, so
    the batch keeps its shape and a policy's queues stay aligned. ``policy.reset(seeds=...)``
    (when accepted) gets one seed per row, derived from the episode's seeds, so a stochastic
    policy gives the same episode whatever the batching; ``num_envs=1`` is one-at-a-time.

    ``canonical_view(observation)``, if given, is called after ``select_action`` with the same
    observation and returns the canonical (ARGUS) views ``[B, 3, h, w]`` (or one image for B = 1);
    videos then show the input views and the canonical view side by side. With ``out_dir``, writes
    ``results.json``, ``results.md`` and ``videos/<task>_<region>_<k>.mp4`` (the first
    ``videos_per_region`` episodes per region). ``env``: one environment, or a list (then
    ``num_envs`` is its length), e.g. to give a privileged policy access. ``meta`` is stored with
    the timing in ``results.json`` (checkpoint, step, training time, machine; callers pass its paths
    through :func:`portable_path`). The ``videos`` are recorded by :func:`portable_path` with the
    run folder ``out_dir/..`` as ``run_dir`` (``final_eval``: the training run), never absolute. ``layouts``: the
    layout family (:func:`eval_seeds`), recorded in the result.

    ``fault`` (:func:`argus_bench.faults.make_fault`; None: none) corrupts what the policy receives: each episode
    draws its fault from its own stream (:meth:`~argus_bench.faults.Fault.episode`, seeded by the episode's seeds),
    and every observation passes through it before :func:`to_policy_observation` (the videos show it too); the
    simulator is untouched. ``results.json`` records it (``fault``, and per episode what was drawn).
    """
    from tqdm import tqdm

    check_plan(regions, episodes_per_region, seed, max_steps, layouts)
    if not (callable(getattr(policy, "select_action", None)) and callable(getattr(policy, "reset", None))):
        raise ValueError(f"policy must have select_action(observation) and reset(); got {type(policy).__name__}")
    plan = [(r, k, *eval_seeds(seed, r, k, layouts)) for r in regions for k in range(episodes_per_region)]
    given = [] if env is None else (list(env) if isinstance(env, (list, tuple)) else [env])
    if given and num_envs is not None and num_envs != len(given):
        raise ValueError(f"num_envs must match the {len(given)} environment(s) passed as env; got {num_envs}")
    n_envs = len(given) or min(int(num_envs or MAX_ENVS), len(plan))
    if n_envs < 1:
        raise ValueError(f"num_envs must be >= 1; got {num_envs}")
    envs = given or [make_env(task, image_size=image_size) for _ in range(n_envs)]
    if any(e.task_name != task for e in envs):
        raise ValueError(f"env must be {task!r} environment(s); got {sorted({e.task_name for e in envs})}")
    steps = int(envs[0].max_episode_steps if max_steps is None else max_steps)
    action_dim = int(np.prod(envs[0].action_space.shape))
    out = Path(out_dir) if out_dir is not None else None
    successes = {r: 0 for r in regions}
    episodes, videos = [], []
    timing = {"env_steps": 0, "policy_s": 0.0, "sim_s": 0.0}
    t_start = time.perf_counter()
    bar = tqdm(total=len(plan), desc=f"eval {method} {task}", disable=not progress)
    try:
        for w0 in range(0, len(plan), n_envs):
            wave = plan[w0:w0 + n_envs]
            B = len(wave)
            t = time.perf_counter()
            obs = [e.reset(options={"cameras": r, "object_seed": so, "camera_seed": sc})[0] for e, (r, k, so, sc) in zip(envs, wave)]
            done = [bool(e.task.is_success()) for e in envs[:B]]
            success, n_steps = list(done), [0] * B
            timing["sim_s"] += time.perf_counter() - t
            _reset_policy(policy, [int(np.random.SeedSequence([so, sc]).generate_state(1)[0]) for _, _, so, sc in wave])
            faults = [fault.episode(so, sc) for _, _, so, sc in wave] if fault is not None else None
            record = [out is not None and k < videos_per_region for _, k, _, _ in wave]
            frames: list[list[np.ndarray]] = [[] for _ in range(B)]
            instruction = envs[0].instruction
            while not all(done):
                seen = obs if faults is None else [f.apply(o, n) for f, o, n in zip(faults, obs, n_steps)]
                pobs = to_policy_observation(seen, instruction, device)
                t = time.perf_counter()
                with torch.inference_mode():
                    actions = _actions_to_numpy(policy.select_action(pobs), B, action_dim)
                timing["policy_s"] += time.perf_counter() - t
                canon = None
                if canonical_view is not None and any(rec and not d for rec, d in zip(record, done)):
                    with torch.inference_mode():
                        canon = _rows_to_uint8(canonical_view(pobs), B)
                t = time.perf_counter()
                for i in range(B):
                    if done[i]:
                        continue
                    if record[i]:
                        views = [seen[i][image_key(n)] for n in CAMERA_NAMES]
                        if canon is not None:
                            views.append(_fit_height(canon[i], envs[i].height))
                        frames[i].append(np.concatenate(views, axis=1))
                    obs[i], _, _, _, info = envs[i].step(actions[i])
                    success[i], n_steps[i] = bool(info["is_success"]), n_steps[i] + 1
                    done[i] = success[i] or n_steps[i] >= steps
                    timing["env_steps"] += 1
                timing["sim_s"] += time.perf_counter() - t
            for i, (region, k, obj_seed, cam_seed) in enumerate(wave):
                successes[region] += int(success[i])
                episodes.append({"region": region, "k": k, "object_seed": obj_seed, "camera_seed": cam_seed,
                                 "success": success[i], "steps": n_steps[i],
                                 "final_state": [float(x) for x in obs[i]["observation.state"]],
                                 "cameras": [asdict(p) for p in envs[i].camera_poses]})
                if faults is not None:
                    episodes[-1]["fault"] = faults[i].summary()
                if record[i] and frames[i]:
                    final = obs[i] if faults is None else faults[i].apply(obs[i], n_steps[i])
                    last = [final[image_key(n)] for n in CAMERA_NAMES]
                    if canonical_view is not None:
                        last.append(frames[i][-1][:, len(CAMERA_NAMES) * envs[i].width:])
                    frames[i].append(np.concatenate(last, axis=1))
                    videos.append(portable_path(write_video(out / "videos" / f"{task}_{region}_{k}", frames[i],
                                                          fps=int(envs[i].metadata.get("render_fps", 10))), out.parent))
            bar.update(B)
            bar.set_postfix({r: successes[r] for r in regions})
    finally:
        bar.close()
        if not given:
            for e in envs:
                e.close()
    timing["seconds"] = time.perf_counter() - t_start
    timing["num_envs"] = n_envs
    timing["env_steps_per_s"] = timing["env_steps"] / max(timing["seconds"], 1e-9)
    timing.update(meta or {})  # what produced the result (checkpoint, step, training time, machine)
    result = EvalResult(task, method, episodes_per_region, successes, episodes, videos, timing, layouts)
    if fault is not None:
        result.fault = fault.record()
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(result.to_json(), out / "results.json")
        atomic_write_text(result.to_markdown() + "\n", out / "results.md")
    return result


class ExpertPolicy:
    """The scripted expert as a policy (privileged: it reads the true object poses from the envs).

    An upper bound for the table and a check of the evaluation loop; pass the same environment(s)
    to :func:`evaluate_policy` (row i of each batch is ``envs[i]``).
    """

    def __init__(self, env: BenchmarkEnv | Sequence[BenchmarkEnv]):
        self.envs = list(env) if isinstance(env, (list, tuple)) else [env]
        self._experts: list | None = None

    def reset(self) -> None:
        self._experts = [e.expert() for e in self.envs]

    def select_action(self, observation: dict[str, Any]) -> torch.Tensor:
        if self._experts is None:
            self.reset()
        n = int(observation["observation.state"].shape[0])
        return torch.from_numpy(np.stack([ex.act() for ex in self._experts[:n]]))
