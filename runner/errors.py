"""How the entry points end on bad input: one ``error:`` line on stderr, once, and the same line in the run's log file."""

from __future__ import annotations

import logging
import sys
from typing import NoReturn

__all__ = ["exit_with_error"]


def exit_with_error(log: logging.Logger, error: BaseException, code: int = 2) -> NoReturn:
    """Print ``error: <message>`` to stderr and write it to the log's *file* handlers only (Hydra's console handler
    would print it a second time), then exit with ``code``."""
    record = log.makeRecord(log.name, logging.ERROR, __file__, 0, "%s", (error,), None)
    seen: set[int] = set()
    for lg in (log, logging.getLogger()):
        for h in lg.handlers:
            if isinstance(h, logging.FileHandler) and id(h) not in seen:
                seen.add(id(h))
                h.handle(record)
    print(f"error: {error}", file=sys.stderr)
    sys.exit(code)
