"""Pick MuJoCo's headless OpenGL backend before ``mujoco`` is first imported.

``MUJOCO_GL`` is read once, when ``mujoco`` is imported. If the user has not set it we choose
``egl`` (hardware EGL on a GPU machine, Mesa's llvmpipe through EGL on a CPU-only one: fastest of
the headless options we measured), or ``osmesa`` when no EGL library is installed but OSMesa is.
"""

from __future__ import annotations

import ctypes.util
import os
import sys


def _choose() -> str | None:
    if os.environ.get("MUJOCO_GL"):
        return None
    if "mujoco" in sys.modules:  # too late to choose; mujoco already picked its backend
        return None
    if sys.platform == "darwin":
        return "cgl"
    if sys.platform.startswith("win"):
        return "glfw"
    if ctypes.util.find_library("EGL"):
        return "egl"
    if ctypes.util.find_library("OSMesa"):
        return "osmesa"
    return "egl"


_backend = _choose()
if _backend is not None:
    os.environ["MUJOCO_GL"] = _backend
    if _backend == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    elif _backend == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
