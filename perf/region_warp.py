"""How a region's cameras move the image of the placement area, against the fixed regime's two cameras.

    python benchmarks/region_warp.py [region=a] [pairs=300] [size=64] [seed=0]

For each drawn camera pair, the placement area's grid (tasks.OBJ_X x OBJ_Y, at z = 0 and 0.12 m) is
projected with the fixed camera and with the drawn one it replaces, and the best 2D similarity between
the two projections is fitted (:func:`argus.geometry.umeyama` on image points). Prints the similarity's
rotation (deg) and scale, the centroid shift (px), the residual after it (px: perspective and parallax,
which no image similarity models), how far a grid point moves in all (px), and, for comparison, the mean
corner shift of kornia's RandomPerspective at a few distortion scales.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from argus_bench.tabletop import tasks  # noqa: E402
from argus_bench.tabletop.cameras import FIXED_POSES, REGIONS, CameraPose  # noqa: E402
from argus.cli import parse_typed, run_tool  # noqa: E402
from argus.geometry import invert_rigid, project_points, transform_points, umeyama  # noqa: E402


def project(poses: list[CameraPose], points: Tensor, size: int) -> Tensor:
    """World ``points [n, 3]`` seen by each of ``poses`` -> pixels ``[len(poses), n, 2]`` of a size x size image."""
    T = torch.tensor(np.stack([p.T_world_cam() for p in poses]), dtype=torch.float64)
    K = torch.tensor(np.stack([p.K(size, size) for p in poses]), dtype=torch.float64)
    return project_points(transform_points(invert_rigid(T), points), K)[0]


OPTIONS = {"region": "a", "pairs": 300, "size": 64, "seed": 0}
USAGE = "python benchmarks/region_warp.py [region=a] [pairs=300] [size=64] [seed=0]"


def parse_args(argv: list[str]) -> dict:
    """``key=value`` arguments -> typed options (ValueError on a bad one)."""
    args = parse_typed(argv, OPTIONS, usage=USAGE, minimum={"pairs": 1, "size": 1})
    if args["region"] not in REGIONS:
        raise ValueError(f"region must be one of {sorted(REGIONS)}; got {args['region']!r}")
    return args


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def bench(args: dict) -> None:
    """Print the figures (see the module docstring)."""
    region, size = REGIONS[str(args["region"])], int(args["size"])
    g = np.linspace(0.0, 1.0, 5)
    (x0, x1), (y0, y1) = tasks.OBJ_X, tasks.OBJ_Y
    grid = torch.tensor([[x0 + a * (x1 - x0), y0 + b * (y1 - y0), z] for a in g for b in g for z in (0.0, 0.12)],
                        dtype=torch.float64)
    rng = np.random.default_rng(int(args["seed"]))
    drawn = [cam for _ in range(int(args["pairs"])) for cam in region.sample_pair(rng)]  # cam0, cam1, cam0, ...
    x = project(list(FIXED_POSES) * int(args["pairs"]), grid, size)  # the fixed camera each drawn one replaces
    y = project(drawn, grid, size)
    s, R, t = umeyama(x, y)
    resid = (y - (s[:, None, None] * x @ R.transpose(-1, -2) + t[:, None])).norm(dim=-1).mean(-1)
    stats = {"image rotation (deg)": torch.rad2deg(torch.atan2(R[:, 1, 0], R[:, 0, 0])), "image scale": s,
             "centroid shift (px)": (y.mean(1) - x.mean(1)).norm(dim=-1),
             "residual after the best similarity (px)": resid,
             "total shift of a grid point (px)": (y - x).norm(dim=-1).mean(-1)}
    print(f"region ({region.name}) vs the fixed cameras, {len(drawn)} cameras, placement area at {size} px:")
    for name, v in stats.items():
        a = v.numpy()
        print(f"  {name}: mean {a.mean():.3f}, 10th-90th percentile {np.percentile(a, 10):.3f} .. {np.percentile(a, 90):.3f}")
    from kornia.augmentation import RandomPerspective

    torch.manual_seed(0)
    for d in (0.1, 0.15, 0.2):
        p = RandomPerspective(d, p=1.0).forward_parameters((2000, 1, size, size))
        print(f"  kornia RandomPerspective({d}): mean corner shift {float((p['end_points'] - p['start_points']).norm(dim=-1).mean()):.2f} px")


if __name__ == "__main__":
    sys.exit(main())
