"""Diagnoses behind results/diagnosis/: scripts that reproduce a finding (the data and its README live there)."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any


def json_probe_main(argv: Sequence[str] | None, parse: Callable[[list[str]], dict[str, Any]],
                    probe: Callable[[dict[str, Any]], dict[str, Any]], usage: str) -> int:
    """A probe tool's ``main``: ``probe(parse(argv))`` printed as JSON, and written atomically to ``out`` when given."""
    from argus.cli import run_tool
    from argus.io import atomic_write_text

    def body(a: dict[str, Any]) -> None:
        text = json.dumps(probe(a), indent=1)
        if a["out"]:
            atomic_write_text(text + "\n", a["out"])
        print(text)

    return run_tool(argv, parse, body, usage)


def load_head(checkpoint: str, task: str = "", use_ema: bool = True) -> tuple[Any, dict[str, Any], str, int]:
    """A probe's trained head: ``(policy, checkpoint dict, its training task, its camera image size)``; ``task``, when
    given, must be that training task (ValueError naming both)."""
    from runner.closed_loop import load_policy, trained_dims

    policy, ckpt = load_policy(checkpoint, "cpu", use_ema)
    trained = str(ckpt["config"]["dataset"]["task"])
    if task and task != trained:
        raise ValueError(f"task must be the checkpoint's training task {trained!r} (or left out); got {task!r}")
    return policy, ckpt, trained, int(trained_dims(policy)[2][0])
