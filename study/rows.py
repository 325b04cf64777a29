"""The rows of the study, read from their configs: ``configs/row/<name>.yaml``, one file per row.

A row file is a Hydra config (``python train.py experiment=cpu row=dp_argus`` trains that row) that selects
the row's head and preprocessing, sets its own overrides and its name (``method``: the results directory
``results/<task>/<regime>/<method>/`` and the row's key), and holds, under ``row:``, what the study needs
beyond training: its table ``label``, its ``order`` in the tables, its ``head`` (the recipe it trains with:
``experiment=<experiment>`` for ``dp``, ``<experiment>_<head>`` otherwise, e.g. ``cpu_dda``) and whether it
is in the grid's ``default`` methods, and whether the study's bar chart shows it (``chart``, default true:
ablations and diagnoses stay in the tables), and what it ``reads`` at test time (the protocol tables' labels).
Adding a row = adding a file.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from study.paths import config_dir

__all__ = ["StudyRow", "default_methods", "label", "load_rows", "order_key", "reads_label", "rows"]


@dataclass(frozen=True)
class StudyRow:
    """One row of the study (one method): its name, table label and order, head, and its file."""

    name: str
    label: str
    order: int
    head: str
    default: bool
    path: Path
    chart: bool = True
    reads: str | None = None  # what the head reads at test time ("sensor depth", "RGB only", "RGB + calibration")

    def experiment(self, base: str = "cpu") -> str:
        """The recipe the row trains with: ``base`` for DP, else ``<base>_<head>`` (``cpu_dda``)."""
        return base if self.head == "dp" else f"{base}_{self.head}"


def load_rows(directory: str | Path) -> dict[str, StudyRow]:
    """Every ``<directory>/<name>.yaml`` as a :class:`StudyRow`, in table order. ValueError naming the file
    when one lacks its ``row:`` block, a field, or names another method than its file."""
    from omegaconf import OmegaConf

    out = []
    for p in sorted(Path(directory).glob("*.yaml")):
        c = OmegaConf.load(p)
        meta = c.get("row")
        if meta is None or c.get("method") != p.stem:
            raise ValueError(f"{p}: a study row must set method: {p.stem} and a row: block; got method={c.get('method')!r}, "
                             f"row={'present' if meta is not None else 'missing'}")
        missing = [k for k in ("label", "order", "head") if meta.get(k) is None]
        if missing:
            raise ValueError(f"{p}: row: must give label, order and head; missing {missing}")
        out.append(StudyRow(p.stem, str(meta.label), int(meta.order), str(meta.head), bool(meta.get("default", False)), p,
                             bool(meta.get("chart", True)), None if meta.get("reads") is None else str(meta.reads)))
    if not out:
        raise ValueError(f"directory must hold the study rows (<name>.yaml); got none in {str(directory)!r}")
    return {r.name: r for r in sorted(out, key=lambda r: (r.order, r.name))}


@functools.lru_cache(maxsize=None)
def _rows(directory: str) -> dict[str, StudyRow]:
    return load_rows(directory)


def rows() -> dict[str, StudyRow]:
    """The checkout's study rows (``configs/row/``), in table order."""
    return _rows(str(config_dir() / "row"))


def default_methods() -> tuple[str, ...]:
    """The rows the grid runs when ``methods=`` is not given (``default: true``)."""
    return tuple(n for n, r in rows().items() if r.default)


def label(method: str) -> str:
    """A method's table label (the name itself for a results directory with no row file)."""
    r = rows().get(method)
    return r.label if r is not None else method


def reads_label(method: str) -> str:
    """A method's label with what it reads: ``DP + ARGUS (canonical view); reads sensor depth`` (the label alone
    for a row that does not say)."""
    r = rows().get(method)
    return label(method) if r is None or r.reads is None else f"{r.label}; reads {r.reads}"


def order_key(method: str) -> tuple[int, int, str]:
    """Sort key of table rows: the rows' ``order``, then methods without a row file, by name."""
    r = rows().get(method)
    return (0, r.order, method) if r is not None else (1, 0, method)
