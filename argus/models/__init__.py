"""Learned models carried by ARGUS (imported lazily: ``argus.models.VGGT`` loads torch modules on first use)."""

from __future__ import annotations

from typing import Any

__all__ = ["VGGT", "VGGTConfig"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from argus.models import vggt

        return getattr(vggt, name)
    raise AttributeError(f"module 'argus.models' has no attribute {name!r}")
