"""Input validation at the public boundary.

Every check raises ``ValueError`` whose message names the argument, what was expected and what
came (see ``CONVENTIONS.md``). Internals trust their inputs; only public entry points call these.

Shape, dtype and device checks are free. Checks of *values* (finite, in range, rigid, invertible)
read tensors back to the host, a device sync per call; :func:`set_value_checks` (or the
``value_checks(False)`` context) switches them off for a training loop whose inputs were checked
once, as kornia's ``KORNIA_CHECK`` switch does.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

import torch
from torch import Tensor


_VALUE_CHECKS = True


def set_value_checks(enabled: bool) -> bool:
    """Turn the value checks on or off (process-wide); returns the previous setting."""
    global _VALUE_CHECKS
    prev, _VALUE_CHECKS = _VALUE_CHECKS, bool(enabled)
    return prev


def value_checks_enabled() -> bool:
    return _VALUE_CHECKS


@contextlib.contextmanager
def value_checks(enabled: bool) -> Iterator[None]:
    """Context in which the value checks are ``enabled`` (restored afterwards)."""
    prev = set_value_checks(enabled)
    try:
        yield
    finally:
        set_value_checks(prev)


def _shape(t: Tensor) -> str:
    return "[" + ", ".join(str(s) for s in t.shape) + "]"


def check_tensor(x: object, name: str) -> Tensor:
    if not isinstance(x, Tensor):
        raise ValueError(f"{name} must be a torch.Tensor; got {type(x).__name__}")
    return x


def check_shape(x: Tensor, name: str, spec: Sequence[int | str | None], desc: str | None = None) -> dict[str, int]:
    """Check ``x`` against a shape spec and return the named sizes.

    ``spec`` entries are ints (fixed size), strings (a named size that must agree across entries
    with the same name) or ``None`` (any size). ``desc`` is the human-readable form used in the
    message, e.g. ``"[B, V, 3, H, W]"``.
    """
    check_tensor(x, name)
    want = desc or "[" + ", ".join("*" if s is None else str(s) for s in spec) + "]"
    if x.ndim != len(spec):
        raise ValueError(f"{name} must be {want} ({len(spec)}-D); got {_shape(x)}")
    sizes: dict[str, int] = {}
    for dim, (s, n) in enumerate(zip(spec, x.shape)):
        if isinstance(s, int) and s != n:
            raise ValueError(f"{name} must be {want}; got {_shape(x)} (dim {dim} should be {s})")
        if isinstance(s, str):
            if s in sizes and sizes[s] != n:
                raise ValueError(f"{name} must be {want}; got {_shape(x)} ({s} differs)")
            sizes[s] = n
    return sizes


def check_finite(x: Tensor, name: str) -> None:
    if _VALUE_CHECKS and x.is_floating_point() and not bool(torch.isfinite(x).all()):
        bad = int((~torch.isfinite(x)).sum())
        raise ValueError(f"{name} must be finite; got {bad} non-finite value(s)")


def check_same_device(**tensors: Tensor | None) -> torch.device:
    items = [(k, v) for k, v in tensors.items() if v is not None]
    dev = items[0][1].device
    for k, v in items[1:]:
        if v.device != dev:
            raise ValueError(
                f"{k} must be on the same device as {items[0][0]} ({dev}); got {v.device}"
            )
    return dev


def check_rigid(T: Tensor, name: str, atol: float = 1e-4) -> None:
    """``T [..., 4, 4]`` must be a rigid transform: orthonormal R with det +1, last row 0 0 0 1."""
    if not _VALUE_CHECKS:
        return
    check_finite(T, name)
    R = T[..., :3, :3].double()
    eye = torch.eye(3, dtype=R.dtype, device=R.device)
    ortho_err = (R.transpose(-1, -2) @ R - eye).abs().amax() if R.numel() else R.new_zeros(())
    det_err = (torch.linalg.det(R) - 1).abs().amax() if R.numel() else R.new_zeros(())
    last = T[..., 3, :].double()
    row = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=last.dtype, device=last.device)
    row_err = (last - row).abs().amax() if last.numel() else last.new_zeros(())
    if ortho_err > atol or det_err > atol:
        raise ValueError(
            f"{name} must be rigid (rotation with R^T R = I, det R = +1); "
            f"got max |R^T R - I| = {float(ortho_err):.2e}, max |det R - 1| = {float(det_err):.2e}"
        )
    if row_err > atol:
        raise ValueError(f"{name} must have last row [0, 0, 0, 1]; got max deviation {float(row_err):.2e}")


def check_intrinsics(K: Tensor, name: str) -> None:
    """``K [..., 3, 3]`` must be a finite, invertible pinhole matrix with positive focal lengths."""
    if not _VALUE_CHECKS:
        return
    check_finite(K, name)
    fx, fy = K[..., 0, 0], K[..., 1, 1]
    if bool((fx <= 0).any()) or bool((fy <= 0).any()):
        raise ValueError(
            f"{name} must have positive focal lengths (non-singular); "
            f"got fx in [{float(fx.min()):.3g}, {float(fx.max()):.3g}], fy in [{float(fy.min()):.3g}, {float(fy.max()):.3g}]"
        )
    row_err = (K[..., 2, :].detach().double() - torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64, device=K.device)).abs()
    if row_err.numel() and float(row_err.max()) > 1e-6:
        raise ValueError(f"{name} must have last row [0, 0, 1] (pinhole); got a deviation of {float(row_err.max()):.2e}")
    det = torch.linalg.det(K.double())
    if bool((det.abs() < 1e-12).any()):
        raise ValueError(f"{name} must be invertible; got a singular matrix (|det| < 1e-12)")


def check_image_size(size: object, name: str = "image_size") -> tuple[int, int]:
    try:
        h, w = (int(s) for s in size)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (H, W) of positive ints; got {size!r}") from None
    if h <= 0 or w <= 0:
        raise ValueError(f"{name} must be a pair (H, W) of positive ints; got {size!r}")
    return h, w
