"""Framing of the benchmark's canonical camera: how much of the image the placement area fills, and how
alike the canonical views of one layout are when the input cameras come from different regions.

    python benchmarks/canonical.py [canonical=fit|perspective] [size=64] [layouts=5]

Prints the placement area's span in the image (fraction of width / height) and, per region, the mean IoU
of the canonical coverage mask (alpha > 0.5) with region (a)'s for the same layouts; writes
outputs/canonical/regions.png (one row per layout: the canonical view from regions a-e).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from argus.cli import parse_typed, run_tool  # noqa: E402
from training.configs import config_dir  # noqa: E402


OPTIONS = {"canonical": "fit", "size": 64, "layouts": 5}
USAGE = "python benchmarks/canonical.py [canonical=fit|perspective|...] [size=64] [layouts=5]"


def parse_args(argv: list[str]) -> dict:
    """``key=value`` arguments -> typed options (ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, usage=USAGE, minimum={"size": 1, "layouts": 1})
    names = sorted(p.stem for p in (config_dir() / "canonical").glob("*.yaml"))
    if a["canonical"] not in names:
        raise ValueError(f"canonical must be one of {', '.join(names)} (configs/canonical); got {a['canonical']!r}")
    return a


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def bench(args: dict) -> None:
    """Print the framing figures and write outputs/canonical/regions.png (see the module docstring)."""
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from argus_bench.tabletop.cameras import REGIONS
    from argus_bench.tabletop.env import TabletopEnv
    from argus_bench.evaluate import eval_seeds, to_policy_observation
    from argus_bench.tabletop.tasks import OBJ_X, OBJ_Y
    from argus.camera import _box, _box_corners
    from argus.geometry import invert_rigid, project_points, transform_points
    from policies.common import obs_to_batch

    size, layouts = args["size"], args["layouts"]
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["dataset=tabletop", "preprocess=argus", f"canonical={args['canonical']}",
                                          "hydra.runtime.output_dir=/tmp", "task_name=x", "output_dir=/tmp"])
    pre = instantiate(cfg.preprocess)
    cam = pre.layer.canonical
    h, w = cam.image_size
    area = _box_corners(_box([[OBJ_X[0], OBJ_Y[0], 0.0], [OBJ_X[1], OBJ_Y[1], 0.12]]))
    uv, _ = project_points(transform_points(invert_rigid(cam.T_world_cam), area.float()), cam.K, cam.orthographic)
    lo, hi = uv.min(0).values, uv.max(0).values
    inside = bool((lo >= 0).all() and hi[0] <= w and hi[1] <= h)
    print(f"canonical {cam.extra_repr()}")
    print(f"placement area spans {float(hi[0] - lo[0]) / w:.1%} of the width, {float(hi[1] - lo[1]) / h:.1%} of the height; "
          f"inside the image: {inside}")
    env = TabletopEnv("pick_place", image_size=size)
    rows, masks = [], {r: [] for r in REGIONS}
    for k in range(layouts):
        row = []
        for r in REGIONS:
            so, sc = eval_seeds(0, r, k)
            obs, _ = env.reset(options={"cameras": r, "object_seed": so, "camera_seed": sc})
            b = {kk: v[:, None] for kk, v in obs_to_batch(to_policy_observation(obs, env.instruction), torch.device("cpu")).items()}
            out, _, _ = pre.run_layer(b)
            masks[r].append(out.mask[0, 0] > 0.5)
            row.append((out.image[0].permute(1, 2, 0).clamp(0, 1).numpy() * 255).astype(np.uint8))
        rows.append(np.concatenate(row, 1))
    env.close()
    for r in REGIONS:
        iou = [float((m & a).sum() / (m | a).sum().clamp(min=1)) for m, a in zip(masks[r], masks["a"])]
        cov = [float(m.float().mean()) for m in masks[r]]
        print(f"region ({r}): coverage {np.mean(cov):.1%}, IoU with (a) {np.mean(iou):.3f}")
    from PIL import Image

    out = REPO / "outputs" / "canonical"
    out.mkdir(parents=True, exist_ok=True)
    img = np.concatenate(rows, 0)
    Image.fromarray(img).resize((img.shape[1] * 3, img.shape[0] * 3), Image.NEAREST).save(out / "regions.png")
    print(f"wrote {out / 'regions.png'}")


if __name__ == "__main__":
    sys.exit(main())
