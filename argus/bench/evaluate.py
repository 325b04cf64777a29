"""Closed-loop evaluation over the five camera regions, in the paper's table layout.

A policy is any object with ``reset()`` and ``select_action(observation) -> action`` (LeRobot
style). ``observation`` has the dataset's keys as torch tensors with batch dim 1:

- ``observation.images.cam{0,1}``: float32 ``[1, 3, H, W]`` in [0, 1]
- ``observation.depth.cam{0,1}``: float32 ``[1, 1, H, W]`` metres, 0 = no measurement
- ``observation.state``: float32 ``[1, 5]``
- ``camera.cam{0,1}.T_world_cam``: float32 ``[1, 16]``; ``camera.cam{0,1}.K``: float32 ``[1, 9]``
- ``task``: a list with the task string

and the action is ``[1, 5]`` or ``[5]`` (tensor or array): ee target x, y, z, yaw, gripper.

For every region (a)-(e) and every object configuration k < K the environment is reset with the
same object layout k (shared across regions) and a camera pair drawn from the region; seeds are
disjoint from the training demonstrations', so evaluation cameras are never training cameras.
``policy.reset()`` is called right after each ``env.reset``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from argus.bench.cameras import REGIONS
from argus.bench.env import TabletopEnv
from argus.bench.scene import CAMERA_NAMES

EVAL_TAG = 104729
"""Mixed into evaluation seeds so they never coincide with the demonstrations' seeds."""


def eval_seeds(seed: int, region: str, k: int) -> tuple[int, int]:
    """(object_seed, camera_seed) of evaluation episode k in ``region``."""
    obj = int(np.random.SeedSequence([int(seed), EVAL_TAG, int(k)]).generate_state(1)[0])
    cam = int(np.random.SeedSequence([int(seed), EVAL_TAG, int(k), ord(region)]).generate_state(1)[0])
    return obj, cam


def to_policy_observation(obs: dict[str, np.ndarray], task: str, device: str | torch.device = "cpu") -> dict[str, Any]:
    """Env observation (numpy, unbatched) -> LeRobot-style batch of 1 (see the module docstring)."""
    out: dict[str, Any] = {}
    for k, v in obs.items():
        t = torch.from_numpy(np.ascontiguousarray(v))
        if k.startswith("observation.images."):
            t = t.permute(2, 0, 1).float().div_(255.0)
        elif k.startswith("observation.depth."):
            t = t[None]
        out[k] = t[None].to(device)
    out["task"] = [task]
    return out


def _action_to_numpy(action: Any) -> np.ndarray:
    if isinstance(action, torch.Tensor):
        action = action.detach().to("cpu", torch.float32).numpy()
    a = np.asarray(action, dtype=np.float32)
    if a.ndim == 2 and a.shape[0] == 1:
        a = a[0]
    if a.shape != (5,):
        raise ValueError(
            f"select_action must return [1, 5] or [5] (x, y, z, yaw, grip); got shape {tuple(np.shape(action))}"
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

    @property
    def regions(self) -> list[str]:
        return list(self.successes)

    def rates(self) -> dict[str, float]:
        """Success rate per region, in percent."""
        return {r: 100.0 * s / self.episodes_per_region for r, s in self.successes.items()}

    def mean(self) -> float:
        """Mean success rate over regions (percent)."""
        return float(np.mean(list(self.rates().values())))

    def stderr(self) -> float:
        """Standard error of the mean over regions (percent): sample std (ddof=1) / sqrt(#regions)."""
        r = np.array(list(self.rates().values()))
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


def markdown_table(results: Sequence[EvalResult]) -> str:
    """The paper's table: one row per method, successes per region (x/K) and mean +- s.e. (%)."""
    if not results:
        raise ValueError("results must hold at least one EvalResult; got none")
    regions = [r for r in REGIONS if any(r in res.successes for res in results)]
    head = "| Method | " + " | ".join(f"({r})" for r in regions) + " | Mean ± SE (%) |"
    sep = "|---|" + "---:|" * len(regions) + "---:|"
    rows = [head, sep]
    for res in results:
        cells = [f"{res.successes[r]}/{res.episodes_per_region}" if r in res.successes else "–" for r in regions]
        rows.append(
            f"| {res.method} ({res.task}) | " + " | ".join(cells) + f" | {res.mean():.1f} ± {res.stderr():.1f} |"
        )
    return "\n".join(rows)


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
    env: TabletopEnv | None = None,
    progress: bool = True,
) -> EvalResult:
    """Run ``policy`` over ``regions`` x ``episodes_per_region`` object configurations.

    ``canonical_view(observation)``, if given, is called after ``select_action`` with the same
    observation and returns the canonical (ARGUS) view as an image; videos then show the input
    views and the canonical view side by side. With ``out_dir``, writes ``results.json``,
    ``results.md`` and ``videos/<region>_<k>.mp4`` (the first ``videos_per_region`` episodes per region).
    ``env`` lets a caller pass its own environment (e.g. to give a privileged policy access).
    """
    from tqdm import tqdm

    unknown = [r for r in regions if r not in REGIONS]
    if unknown or not regions:
        raise ValueError(f"regions must be a non-empty subset of {list(REGIONS)}; got {list(regions)}")
    if episodes_per_region < 1:
        raise ValueError(f"episodes_per_region must be >= 1; got {episodes_per_region}")
    if not (callable(getattr(policy, "select_action", None)) and callable(getattr(policy, "reset", None))):
        raise ValueError(f"policy must have select_action(observation) and reset(); got {type(policy).__name__}")
    own_env = env is None
    env = env or TabletopEnv(task, image_size=image_size)
    if env.task_name != task:
        raise ValueError(f"env must be a {task!r} environment; got {env.task_name!r}")
    steps = int(max_steps or env.max_episode_steps)
    out = Path(out_dir) if out_dir is not None else None
    successes = {r: 0 for r in regions}
    episodes, videos = [], []
    bar = tqdm(total=len(regions) * episodes_per_region, desc=f"eval {method} {task}", disable=not progress)
    try:
        for region in regions:
            for k in range(episodes_per_region):
                obj_seed, cam_seed = eval_seeds(seed, region, k)
                obs, info = env.reset(options={"cameras": region, "object_seed": obj_seed, "camera_seed": cam_seed})
                policy.reset()
                record = out is not None and k < videos_per_region
                frames: list[np.ndarray] = []
                success, t = bool(info["is_success"]), 0
                while not success and t < steps:
                    pobs = to_policy_observation(obs, env.instruction, device)
                    with torch.inference_mode():
                        action = _action_to_numpy(policy.select_action(pobs))
                    if record:
                        views = [obs[f"observation.images.{n}"] for n in CAMERA_NAMES]
                        if canonical_view is not None:
                            views.append(_fit_height(_to_uint8_image(canonical_view(pobs)), env.height))
                        frames.append(np.concatenate(views, axis=1))
                    obs, _, terminated, _, info = env.step(action)
                    success, t = bool(info["is_success"]), t + 1
                successes[region] += int(success)
                episodes.append(
                    {
                        "region": region,
                        "k": k,
                        "object_seed": obj_seed,
                        "camera_seed": cam_seed,
                        "success": success,
                        "steps": t,
                        "cameras": [asdict(p) for p in env.camera_poses],
                    }
                )
                if record and frames:
                    frames.append(
                        np.concatenate(
                            [obs[f"observation.images.{n}"] for n in CAMERA_NAMES]
                            + ([frames[-1][:, 2 * env.width :]] if canonical_view is not None else []),
                            axis=1,
                        )
                    )
                    videos.append(str(write_video(out / "videos" / f"{task}_{region}_{k}", frames)))
                bar.update(1)
                bar.set_postfix({r: successes[r] for r in regions})
    finally:
        bar.close()
        if own_env:
            env.close()
    result = EvalResult(task, method, episodes_per_region, successes, episodes, videos)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(result.to_json())
        (out / "results.md").write_text(result.to_markdown() + "\n")
    return result


class ExpertPolicy:
    """The scripted expert as a policy (privileged: it reads the true object poses from ``env``).

    An upper bound for the table and a check of the evaluation loop; pass the same ``env`` to
    :func:`evaluate_policy`.
    """

    def __init__(self, env: TabletopEnv):
        self.env = env
        self._expert = None

    def reset(self) -> None:
        self._expert = self.env.expert()

    def select_action(self, observation: dict[str, Any]) -> torch.Tensor:
        if self._expert is None:
            self.reset()
        return torch.from_numpy(self._expert.act())[None]
