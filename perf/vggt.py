"""Forward time and peak memory of VGGT: aggregator and each head separately, and ARGUS's backend call.

    python benchmarks/vggt.py                       # 1B, 2 views, 518 wide, CUDA (bf16) if present else CPU (fp32)
    python benchmarks/vggt.py device=cpu repeats=1
    python benchmarks/vggt.py weights=facebook/VGGT-1B   # the real checkpoint (cached or downloadable)
    python benchmarks/vggt.py config=../shared/reference/vggt/tiny/config.json   # a small variant

Options (key=value): ``device`` auto | cpu | cuda; ``views`` (2); ``width`` (518) input width after
preprocessing (a multiple of 14); ``height_in`` (480) raw input height (width 640), crop mode; ``weights``
checkpoint path or hub id (default: random weights); ``config`` config.json of a small variant (default: 1B);
``repeats`` timed calls (default 10 on CUDA, 1 on CPU); ``warmup`` untimed calls first (default 3 on CUDA,
0 on CPU); ``compile`` (false) torch.compile the aggregator; ``threads`` torch intra-op threads on CPU.

Without ``weights`` the model has random weights (timing does not depend on them); the output
says so. Peak memory: ``torch.cuda.max_memory_allocated`` on CUDA; on CPU the peak resident set
size above the level before the stage, sampled every 2 ms from ``/proc/self/statm``.
"""

from __future__ import annotations

import os
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from argus.cli import parse_typed, run_tool, to_device  # noqa: E402
from argus.models.vggt import VGGT, VGGTConfig, preprocess_images  # noqa: E402
from argus.reconstruction.vggt import VGGTReconstruction  # noqa: E402


class RSSPeak:
    """Peak RSS (bytes) above the starting level while the context is open (Linux /proc)."""

    def __init__(self, period: float = 0.002) -> None:
        self.period = period
        self.page = os.sysconf("SC_PAGE_SIZE")
        self.peak = 0

    def _rss(self) -> int:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * self.page

    def _run(self) -> None:
        while not self._stop.is_set():
            self.peak = max(self.peak, self._rss() - self.base)
            time.sleep(self.period)

    def __enter__(self) -> RSSPeak:
        self.base = self._rss()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._t.join()
        self.peak = max(self.peak, self._rss() - self.base)


def measure(fn: Callable[[], object], device: torch.device, repeats: int, warmup: int) -> tuple[list[float], float]:
    """Times (s) of ``repeats`` calls after ``warmup``, and the peak memory (bytes) of one call."""
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    for _ in range(warmup):
        fn()
    sync()
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
        base = torch.cuda.memory_allocated(device)
    times = []
    rss = RSSPeak() if device.type == "cpu" else None
    for i in range(repeats):
        if rss is not None and i == 0:
            rss.__enter__()
        t0 = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - t0)
        if rss is not None and i == 0:
            rss.__exit__()
    peak = (torch.cuda.max_memory_allocated(device) - base) if device.type == "cuda" else rss.peak  # type: ignore[union-attr]
    return times, float(peak)


OPTIONS = {"device": "auto", "views": 2, "width": 518, "height_in": 480, "weights": str, "config": str,
           "repeats": int, "warmup": int, "compile": False, "threads": int}
USAGE = ("python benchmarks/vggt.py [device=auto|cpu|cuda] [views=2] [width=518] [height_in=480] [weights=...] "
         "[config=<config.json>] [repeats=N] [warmup=N] [compile=false] [threads=N]")


def parse_args(argv: list[str]) -> SimpleNamespace:
    """``key=value`` arguments -> typed options as attributes (``device`` a torch.device; ValueError on a bad one)."""
    a = parse_typed(argv, OPTIONS, usage=USAGE, minimum={**dict.fromkeys(("views", "width", "height_in", "repeats", "threads"), 1),
                                                         "warmup": 0})
    if a["config"] is not None and not Path(a["config"]).is_file():
        raise ValueError(f"config must be a VGGT config.json file; got {a['config']!r}")
    return SimpleNamespace(**{**a, "device": to_device("device", a["device"])})


def main(argv: list[str] | None = None) -> int:
    return run_tool(argv, parse_args, bench, __doc__)


def bench(args: SimpleNamespace) -> None:
    """Time and measure each stage (see the module docstring); prints a table."""
    device = args.device
    repeats = args.repeats if args.repeats is not None else (10 if device.type == "cuda" else 1)
    warmup = args.warmup if args.warmup is not None else (3 if device.type == "cuda" else 0)
    if args.threads:
        torch.set_num_threads(args.threads)
    cfg = VGGTConfig.from_json(args.config) if args.config else VGGTConfig()

    t0 = time.perf_counter()
    if args.weights:
        model = VGGT.from_pretrained(args.weights, cfg, heads=("camera", "depth", "point"), device=device)
        wdesc = f"weights: {args.weights}"
    else:
        with torch.device("meta"):
            model = VGGT(cfg)
        model = model.to_empty(device=device)
        g = torch.Generator(device=device).manual_seed(0)
        with torch.no_grad():
            for p in model.parameters():
                p.normal_(0.0, 0.02, generator=g)
        model.aggregator.reset_buffers(device)
        wdesc = "weights: RANDOM (no checkpoint given; timings do not depend on the weights)"
    model.eval().requires_grad_(False)
    if args.compile:
        model.aggregator.compile()
    build_s = time.perf_counter() - t0

    raw = torch.rand(1, args.views, 3, args.height_in, 640, generator=torch.Generator().manual_seed(0)).to(device)
    K = torch.tensor([[500.0, 0, 320], [0, 500, args.height_in / 2], [0, 0, 1]], device=device).expand(
        1, args.views, 3, 3
    )
    images = preprocess_images(raw, K, target_size=args.width, patch_size=cfg.patch_size).images
    H, W = images.shape[-2:]
    amp = model.amp_dtype(device)
    dtype_name = {None: "fp32", torch.bfloat16: "bf16", torch.float16: "fp16"}[amp]

    state: dict = {}

    def run_aggregator() -> None:
        with torch.no_grad(), torch.autocast(device.type, dtype=amp, enabled=amp is not None):
            state["tokens"], state["psi"] = model.aggregator(images)

    run_aggregator()  # tokens for the heads
    tok = [t.float() for t in state["tokens"]]

    def head(name: str) -> Callable[[], object]:
        def f() -> object:
            with torch.no_grad():
                if name == "camera":
                    return model.camera_head(tok[-1])
                return getattr(model, f"{name}_head")(tok, (H, W), state["psi"])

        return f

    E = torch.eye(4, device=device).expand(1, args.views, 4, 4)

    def backend() -> Callable[[], object]:
        # Built last: the backend keeps only the camera and depth heads.
        rec = VGGTReconstruction(model=model, image_width=args.width)
        return lambda: rec(raw, K, E)

    rows = [
        ("aggregator", lambda: run_aggregator, dtype_name),
        ("camera head", lambda: head("camera"), "fp32"),
        ("depth head", lambda: head("depth"), "fp32"),
        ("point head", lambda: head("point"), "fp32"),
        ("VGGTReconstruction (preprocess+aggregator+camera+depth+unproject)", backend, f"{dtype_name}+fp32"),
    ]
    name = "VGGT-1B" if args.config is None else f"VGGT ({args.config})"
    dev_name = (
        torch.cuda.get_device_name(device) if device.type == "cuda" else f"CPU, {torch.get_num_threads()} threads"
    )
    print(
        f"{name}, {args.views} views of {H}x{W} (from {args.height_in}x640, crop), {dev_name}, "
        f"torch {torch.__version__}"
    )
    print(f"{wdesc}; built in {build_s:.1f} s; {repeats} timed call(s) after {warmup} warm-up call(s)")
    mem_kind = "peak CUDA alloc" if device.type == "cuda" else "peak RSS increase"
    print(f"| stage | dtype | time (ms) | {mem_kind} (MiB) |")
    print("| --- | --- | --- | --- |")
    for label, make, dt in rows:
        times, peak = measure(make(), device, repeats, warmup)
        mean = 1e3 * statistics.mean(times)
        spread = f" ± {1e3 * statistics.stdev(times):.1f}" if len(times) > 1 else ""
        print(f"| {label} | {dt} | {mean:.1f}{spread} | {peak / 2**20:.0f} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
