"""How tightly a raw camera frames the canonical box, as recorded and framed (``preprocess.frame``, the protocol's
framed64), beside the canonical view.

    python perf/framed.py [experiment=cpu] [size=128] [frame=64] [seed=1]

For the first validation layout (``seed`` 1: the shared validation family) of the fixed training cameras and of
each region's cameras, prints the box's projected bounding box (width x height pixels, and the longer side as a
fraction of the image) in the raw ``size`` px view, in its ``frame`` px framed view and in the recipe's canonical
view; writes outputs/framed/views.png (per row: cam0 raw | cam0 framed | cam1 raw | cam1 framed | canonical).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from argus.cli import parse_typed, run_tool  # noqa: E402

OPTIONS = {"experiment": "cpu", "size": 128, "frame": 64, "seed": 1}
USAGE = "python perf/framed.py [experiment=cpu] [size=128] [frame=64] [seed=1]"


def parse_args(argv: list[str]) -> dict:
    """``key=value`` arguments -> typed options (ValueError on a bad one)."""
    return parse_typed(argv, OPTIONS, usage=USAGE, minimum={"size": 8, "frame": 8, "seed": 0})


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def _span(corners: torch.Tensor, K: torch.Tensor, T_world_cam: torch.Tensor) -> tuple[float, float]:
    """Width and height (pixels) of the bounding box of ``corners [8, 3]`` projected by ``K``, ``T_world_cam``."""
    from argus.geometry import invert_rigid, project_points, transform_points

    uv, _ = project_points(transform_points(invert_rigid(T_world_cam), corners), K)
    ext = uv.max(-2).values - uv.min(-2).values
    return float(ext[0]), float(ext[1])


def bench(args: dict) -> None:
    """Print the spans and write outputs/framed/views.png (see the module docstring)."""
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate
    from PIL import Image

    from argus_bench.evaluate import eval_seeds, to_policy_observation
    from argus_bench.tabletop.cameras import REGIONS
    from argus_bench.tabletop.env import TabletopEnv
    from policies.common import obs_to_batch
    from training.configs import config_dir

    size, fs = args["size"], args["frame"]
    common = [f"experiment={args['experiment']}", "dataset=tabletop", "hydra.runtime.output_dir=/tmp", "task_name=x",
              "output_dir=/tmp"]
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        none = compose("train", overrides=[*common, "preprocess=none_framed", f"preprocess.frame.size=[{fs},{fs}]"])
        argus = compose("train", overrides=[*common, "preprocess=argus"])
    framed, canon = instantiate(none.preprocess), instantiate(argus.preprocess)
    corners = framed.frame.corners
    cam = canon.layer.canonical
    ch, cw = cam.image_size
    cx, cy = _span(corners, cam.K, cam.T_world_cam)
    print(f"box {none.dataset.canonical.box}, margin {framed.frame.margin}; canonical view {ch} px: "
          f"{cx:.1f} x {cy:.1f} px (longer side {max(cx, cy) / cw:.1%} of the view)")
    print(f"{'cameras':>8} {'cam':>4} | {'raw ' + str(size) + ' px':>22} | {'framed ' + str(fs) + ' px':>22}")
    env = TabletopEnv("pick_place", image_size=size)
    rows = []
    for region in ["fixed", *REGIONS]:
        so, sc = eval_seeds(args["seed"], "a" if region == "fixed" else region, 0)
        obs, _ = env.reset(options={"cameras": region, "object_seed": so, "camera_seed": sc})
        b = {k: v[:, None] for k, v in obs_to_batch(to_policy_observation(obs, env.instruction), torch.device("cpu")).items()}
        v = framed.gather(b)
        raw = {c: b[f"observation.images.{c}"][0, 0] for c in framed.cameras}
        tiles = []
        for i, c in enumerate(framed.cameras):
            K = b[f"camera.{c}.K"][0, 0].reshape(3, 3)
            T = b[f"camera.{c}.T_world_cam"][0, 0].reshape(4, 4)
            rx, ry = _span(corners, K, T)
            fx, fy = _span(corners, v["K"][0, 0, i], T)
            print(f"{region:>8} {c:>4} | {rx:5.1f} x {ry:5.1f} ({max(rx, ry) / size:5.1%}) | "
                  f"{fx:5.1f} x {fy:5.1f} ({max(fx, fy) / fs:5.1%})")
            up = torch.nn.functional.interpolate(v["images"][0, 0, i][None], size=(size, size), mode="nearest")[0]
            tiles += [raw[c], up]
        with torch.no_grad():
            out, _, _ = canon.run_layer(b)
        tiles.append(torch.nn.functional.interpolate(out.image[:1].clamp(0, 1), size=(size, size), mode="nearest")[0])
        rows.append(torch.cat(tiles, -1))
    env.close()
    out = REPO / "outputs" / "framed"
    out.mkdir(parents=True, exist_ok=True)
    img = (torch.cat(rows, -2).permute(1, 2, 0).clamp(0, 1).numpy() * 255).astype(np.uint8)
    Image.fromarray(img).save(out / "views.png")
    print(f"wrote {out / 'views.png'}")


if __name__ == "__main__":
    sys.exit(main())
