"""What a training run was composed from, recorded in its results file so that the study can tell a protocol cell
(trained on the protocol's recipe, nothing added) from an exploratory one (``study.protocol``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from runner.checkpoint import _VOLATILE

__all__ = ["CELL_KEYS", "recipe_record"]

CELL_KEYS = ("experiment", "row", "dataset.task", "dataset.regime", "dataset.root", "dataset.repo_id", "seed")
"""Overrides that name the cell (or where its data lives), not a change of recipe: ``python -m study run`` passes them."""


def recipe_record(choices: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """``{"experiment", "row", "overrides"}`` of a run: Hydra's ``runtime.choices`` (the recipe and the study row it
    composed) and the command-line ``overrides`` that change what is learned: all but the cell's own
    (:data:`CELL_KEYS`) and the run-local ones that :func:`runner.checkpoint.config_hash` leaves out
    (``final_eval.*``, ``device``, ``paths.*``, ...), in the order given. A protocol cell has none."""
    extra = []
    for o in overrides:
        key = str(o).split("=", 1)[0].lstrip("+~")
        if key in CELL_KEYS or key.split(".", 1)[0] in _VOLATILE:
            continue
        extra.append(str(o))
    return {"experiment": choices.get("experiment"), "row": choices.get("row"), "overrides": extra}
