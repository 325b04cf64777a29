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
