"""KYC diagnosis: how much of a trained KYC head's stem response comes from the ray channels.

    python -m study stem-probe [checkpoint=outputs/diagnosis/kyc_fixed/dp_kyc_absolute/checkpoints/last.pt] \\
        [root=data/bench_pick_place_fixed_cpu64] [frames=32] [out=results/diagnosis/kyc_fixed/stem_probe.txt]

The checkpoint is the one ``study/diagnosis/retrain_and_score.sh dp_kyc_absolute`` trains (that script runs
this probe on it). Splits the first convolution of each camera encoder into its RGB and ray parts, on
``frames`` training frames (eval mode: centre crop), and prints (and writes to ``out``; ``out=`` to only print)
their weight norms, spatial variance (within an image) and variance across frames (what tells layouts apart).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from argus.cli import parse_kv, run_tool, to_int
from argus.io import atomic_write_text

__all__ = ["main", "stem_probe"]

ARGS = {"checkpoint": "outputs/diagnosis/kyc_fixed/dp_kyc_absolute/checkpoints/last.pt",
        "root": "data/bench_pick_place_fixed_cpu64", "frames": "32", "out": "results/diagnosis/kyc_fixed/stem_probe.txt"}


@torch.no_grad()
def stem_probe(policy: nn.Module, root: str | Path, frames: int = 32) -> list[str]:
    """One line per camera encoder: ``|W_rgb|``, ``|W_ray|`` of its first convolution, and the spatial and
    across-frame variance of the RGB and ray parts of its response on ``frames`` frames of ``root``."""
    from study.offline import _frames_dataset

    ds = _frames_dataset(policy, root)
    items = [ds[int(i)] for i in range(0, len(ds), max(1, len(ds) // frames))][:frames]
    batch = torch.utils.data.default_collate(items)
    obs = {k: v for k, v in batch.items() if k != "action" and not k.endswith("_is_pad")}
    views = policy.preprocess(obs)["views"][:, -1]  # [B, N, C, h, w]: RGB then the six ray channels
    if views.shape[2] <= 3:
        raise ValueError(f"checkpoint must be a KYC head (rays beside RGB: 9 input channels); got {views.shape[2]} channels")
    encs = policy.model.rgb_encoder if isinstance(policy.model.rgb_encoder, nn.ModuleList) else [policy.model.rgb_encoder]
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
        from policies.evaluation import load_policy

        policy, _ = load_policy(a["checkpoint"])
        text = "\n".join(stem_probe(policy, a["root"], a["frames"])) + "\n"
        print(text, end="")
        if a["out"]:
            Path(a["out"]).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(text, a["out"])

    return run_tool(argv, parse_args, body, __doc__)


if __name__ == "__main__":
    sys.exit(main())
