"""The ``key=value`` command lines of the project's tools: one parser, one error convention."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Mapping, Sequence

__all__ = ["parse_kv", "run"]


def parse_kv(args: Sequence[str], keys: Mapping[str, str | None] | Iterable[str], required: Sequence[str] = (),
             usage: str = "") -> dict[str, str]:
    """``key=value`` arguments -> dict. ``keys``: the accepted keys, or a mapping of them to defaults
    (``None``: no default). ValueError on a malformed argument, an unknown key or a missing required one."""
    defaults = dict(keys) if isinstance(keys, Mapping) else dict.fromkeys(keys)
    names = ", ".join(sorted(defaults))
    out = {k: v for k, v in defaults.items() if v is not None}
    for a in args:
        k, sep, v = a.partition("=")
        if not sep:
            raise ValueError(f"arguments must be key=value (keys: {names}); got {a!r}")
        if k not in defaults:
            raise ValueError(f"unknown option {k!r}; expected one of {names}")
        out[k] = v
    for k in required:
        if k not in out:
            raise ValueError(f"{k}=... is required" + (f" (usage: {usage})" if usage else ""))
    return out


def run(body: Callable[[], int | None]) -> int:
    """A tool's exit code: ``body()``'s (0 for None), or 2 with one ``error: ...`` line for a ValueError."""
    try:
        rc = body()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0 if rc is None else int(rc)
