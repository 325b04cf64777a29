"""The README's headline block: the text between its study markers, rewritten from the cell files."""

from __future__ import annotations

import re
from pathlib import Path

from argus.io import atomic_write_text

__all__ = ["README_END", "README_START", "rewrite_block"]

README_START, README_END = "<!-- study:start (python -m study report) -->", "<!-- study:end -->"
"""The markers a README gets; any ``<!-- study:start ... -->`` is recognised and kept as it is."""

_START = re.compile(r"<!-- study:start\b[^>]*-->")


def rewrite_block(readme: str | Path, body: str) -> Path:
    """Replace the text between ``readme``'s start and end markers with ``body`` (markers kept, the rest
    untouched; written atomically). ValueError when the file lacks them."""
    readme = Path(readme)
    text = readme.read_text() if readme.is_file() else ""
    m = _START.search(text)
    end = text.find(README_END, m.end()) if m else -1
    if m is None or end < 0:
        raise ValueError(f"readme {str(readme)!r} must hold the markers {README_START!r} and {README_END!r} (in that order)")
    atomic_write_text(text[:m.end()] + "\n" + body + "\n" + text[end:], readme)
    return readme
