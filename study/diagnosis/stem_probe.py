"""KYC diagnosis: how much of a trained KYC head's stem response comes from the ray channels.

    python -m study stem-probe [checkpoint=outputs/diagnosis/kyc_fixed/dp_kyc_absolute/checkpoints/last.pt] \\
        [root=data/bench_pick_place_fixed_cpu64] [frames=32] [out=FILE]

The checkpoint is the one ``study/diagnosis/retrain_and_score.sh dp_kyc_absolute`` trains (that script runs
this probe on it). Splits the first convolution of each camera encoder into its RGB and ray parts, on
``frames`` training frames (eval mode: centre crop), and prints their weight norms, spatial variance (within an
image) and variance across frames (what tells layouts apart); it writes them to ``out`` only when given, so probing
another checkpoint never overwrites a committed file.
Then, for any DP head (KYC or not), where its spatial-softmax keypoints go: their spread across the frames (mean
over keypoints of the std of their image position, in the softmax's [-1, 1] coordinates) and, for KYC, the same
with the ray channels zeroed and how far zeroing them moves the keypoints (do constant rays pin the keypoints?).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from argus.cli import parse_kv, run_tool, to_int
from argus.io import atomic_write_text

__all__ = ["keypoint_probe", "main", "stem_probe"]

ARGS = {"checkpoint": "outputs/diagnosis/kyc_fixed/dp_kyc_absolute/checkpoints/last.pt",
        "root": "data/bench_pick_place_fixed_cpu64", "frames": "32", "out": ""}


def _views_and_encoders(policy: nn.Module, root: str | Path, frames: int) -> tuple[torch.Tensor, list[nn.Module]]:
    """``views [B, N, C, h, w]`` of ``frames`` frames spread over ``root`` (last observation step), and one image
    encoder per view (a shared encoder repeated)."""
    from study.offline import _frames_dataset

    ds = _frames_dataset(policy, root)
    items = [ds[int(i)] for i in range(0, len(ds), max(1, len(ds) // frames))][:frames]
    batch = torch.utils.data.default_collate(items)
    obs = {k: v for k, v in batch.items() if k != "action" and not k.endswith("_is_pad")}
    views = policy.preprocess(obs)["views"][:, -1]
    enc = policy.model.rgb_encoder
    return views, list(enc) if isinstance(enc, nn.ModuleList) else [enc] * views.shape[1]


@torch.no_grad()
def keypoint_probe(policy: nn.Module, root: str | Path, frames: int = 32) -> list[str]:
    """One line per view: the spread of the encoder's spatial-softmax keypoints across ``frames`` frames of
    ``root`` (eval mode: centre crop) and, for a KYC head, the spread with the rays zeroed and the mean
    keypoint shift zeroing them causes."""
    return _keypoint_lines(*_views_and_encoders(policy, root, frames), rays=_is_kyc(policy))


def _is_kyc(policy: nn.Module) -> bool:
    """Whether channels 3: of the views are KYC's Plucker rays (an ARGUS head's extra channels are not)."""
    return getattr(policy.preprocess, "name", None) == "kyc"


def _keypoint_lines(views: torch.Tensor, encs: list[nn.Module], rays: bool) -> list[str]:
    lines = []
    for n, enc in enumerate(encs):
        x = enc.center_crop(views[:, n]) if enc.do_crop else views[:, n]
        kp = enc.pool(enc.backbone(x))  # [B, K, 2]
        line = f"camera {n}: keypoint spread {kp.std(0).norm(dim=-1).mean():.3f}"
        if rays:  # channels 3: are the six ray channels
            kp0 = enc.pool(enc.backbone(torch.cat([x[:, :3], torch.zeros_like(x[:, 3:])], dim=1)))
            line += (f"; rays zeroed: spread {kp0.std(0).norm(dim=-1).mean():.3f}, "
                     f"keypoints moved {(kp0 - kp).norm(dim=-1).mean():.3f}")
        lines.append(line)
    return lines


@torch.no_grad()
def stem_probe(policy: nn.Module, root: str | Path, frames: int = 32) -> list[str]:
    """One line per camera encoder: ``|W_rgb|``, ``|W_ray|`` of its first convolution, and the spatial and
    across-frame variance of the RGB and ray parts of its response on ``frames`` frames of ``root``."""
    return _stem_lines(*_views_and_encoders(policy, root, frames))


def _stem_lines(views: torch.Tensor, encs: list[nn.Module]) -> list[str]:
    if views.shape[2] <= 3:  # views: RGB then the six ray channels
        raise ValueError(f"checkpoint must be a KYC head (rays beside RGB: 9 input channels); got {views.shape[2]} channels")
    spatial = lambda t: t.var(dim=(-2, -1)).mean().item()  # noqa: E731 - within an image, averaged over channels and frames
    across = lambda t: t.var(dim=0).mean().item()  # noqa: E731 - between frames: what tells layouts apart
    lines = []
    for n, enc in enumerate(encs):
        conv = enc.backbone[0]
        x, W = views[:, n], conv.weight
        rgb = nn.functional.conv2d(x[:, :3], W[:, :3], None, conv.stride, conv.padding)
        ray = nn.functional.conv2d(x[:, 3:], W[:, 3:], None, conv.stride, conv.padding)
        lines.append(f"camera {n}: |W_rgb| {W[:, :3].norm():.3f} |W_ray| {W[:, 3:].norm():.3f}; spatial var rgb {spatial(rgb):.4f} "
                     f"ray {spatial(ray):.4f}; across-frame var rgb {across(rgb):.5f} ray {across(ray):.5f}")
    return lines


def parse_args(argv: Sequence[str]) -> dict[str, str | int]:
    a = parse_kv(argv, ARGS)
    return {**a, "frames": to_int("frames", a["frames"], 1)}


def main(argv: Sequence[str] | None = None) -> int:
    def body(a: dict) -> None:
        from runner.closed_loop import load_policy

        policy, _ = load_policy(a["checkpoint"])
        with torch.no_grad():  # one pass over the frames serves both probes
            views, encs = _views_and_encoders(policy, a["root"], a["frames"])
            kyc = _is_kyc(policy)
            lines = (_stem_lines(views, encs) if kyc else []) + _keypoint_lines(views, encs, rays=kyc)
        text = "\n".join(lines) + "\n"
        print(text, end="")
        if a["out"]:
            Path(a["out"]).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(text, a["out"])

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
