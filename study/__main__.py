"""``python -m study <tool> key=value ...``: the study's tools behind one entry point.

    python -m study                 the tools, one line each (also: help)
    python -m study help <tool>     a tool's usage
    python -m study <tool> ...      run it; a bad argument exits with 2 and one ``error: ...`` line on stderr
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

__all__ = ["TOOLS", "main"]

TOOLS: dict[str, tuple[str, str]] = {
    "run": ("study.grid", "train and evaluate the grid's missing cells (run curves: the learning curves)"),
    "search": ("study.search", "the protocol's tuning search: train a stage's missing settings (search report: decide)"),
    "faults": ("study.faults", "the fault sweep: every level of every fault on the sealed cells' last checkpoints"),
    "report": ("study.report.cli", "docs/results.md, its charts and the README table from the result files"),
    "offline": ("study.offline", "a checkpoint's action-chunk error on dataset frames"),
    "reconstruction": ("study.reconstruction_eval", "the RGB-only VGGT against sensor depth, in canonical views"),
    "figures": ("study.figures", "the protocol figure: the five camera regions and sample views"),
    "stem-probe": ("study.diagnosis.stem_probe", "KYC diagnosis: the stem convolution's RGB and ray responses"),
    "mw-views": ("study.diagnosis.metaworld_views", "Meta-World diagnosis: canonical coverage and visibility per region"),
    "grasp-probe": ("study.diagnosis.grasp_probe", "Meta-World diagnosis: where a head closes its gripper against the object"),
    "position-probe": ("study.diagnosis.position_probe", "Meta-World diagnosis: how much of the object's position a head's input holds"),
}
"""tool -> (module with ``main(argv)``, one line on what it does)."""


def _tools() -> str:
    w = max(map(len, TOOLS))
    return "\n".join(["usage: python -m study <tool> key=value ...   (python -m study help <tool>: its usage)", "",
                      *(f"  {name:<{w}}  {line}" for name, (_, line) in TOOLS.items())])


def _tool(name: str):
    """The tool's module (imported only when used: ``python -m study`` alone loads no torch)."""
    if name not in TOOLS:
        raise ValueError(f"tool must be one of {', '.join(TOOLS)}; got {name!r} (python -m study lists them)")
    return importlib.import_module(TOOLS[name][0])


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or (args[0] in ("help", "-h", "--help") and len(args) == 1):
        print(_tools())
        return 0
    from argus.cli import run  # here, not above: the bare listing loads no torch

    if args[0] in ("help", "-h", "--help"):
        return run(lambda: print(_tool(args[1]).__doc__))
    if args[0] not in TOOLS:
        return run(lambda: _tool(args[0]))  # exit 2, one line
    return int(_tool(args[0]).main(args[1:]))


if __name__ == "__main__":
    sys.exit(main())
