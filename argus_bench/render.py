"""Headless RGB-D rendering of MuJoCo cameras with exact metric z-depth.

One OpenGL context per renderer; RGB and depth are read from the same render pass. Multisampling
is off (``offsamples=0`` in the MJCF) so every pixel's depth is the depth of the surface at that
pixel's centre. OpenGL buffers are bottom-up, so rows are flipped once here.
"""

from __future__ import annotations

import atexit
import os
import sys
import weakref

import numpy as np

from argus_bench import _gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

import mujoco  # noqa: E402

MAX_DEPTH = 4.0
"""Depth beyond this range (m), and the sky, is reported as 0 (no measurement)."""


def colorize_depth(depth: np.ndarray) -> np.ndarray:
    """Depth ``[H, W]`` m -> uint8 RGB ``[H, W, 3]`` for pictures (near warm, far cool, no measurement black)."""
    v = depth[depth > 0]
    near, far = (np.percentile(v, 1), np.percentile(v, 90)) if v.size else (0.0, 1.0)
    t = np.clip((depth - near) / max(far - near, 1e-6), 0.0, 1.0) ** 0.7
    rgb = np.stack([1.0 - t, 0.35 + 0.3 * np.sin(np.pi * t), t], axis=-1)
    rgb[depth <= 0] = 0.0
    return (rgb * 255).astype(np.uint8)


_LIVE: weakref.WeakSet = weakref.WeakSet()
_HOOKED = False


def _close_all() -> None:
    for r in list(_LIVE):
        r.close()


def _hook_exit() -> None:
    # Registered after the first GL context exists, hence after MuJoCo's EGL atexit hook, so it runs
    # first (LIFO) and frees our contexts before EGL is terminated (else noisy __del__ errors).
    global _HOOKED
    if not _HOOKED:
        atexit.register(_close_all)
        _HOOKED = True


def _gl_context_class():
    """MuJoCo's GL context class; EGL when ``mujoco`` was imported headless before we could set MUJOCO_GL."""
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless and os.environ.get("MUJOCO_GL", "") == "":
        from mujoco.egl import GLContext

        return GLContext
    return mujoco.GLContext


class RGBDRenderer:
    """Renders ``height x width`` RGB (uint8) and z-depth (float32, metres) of model cameras."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int, max_depth: float = MAX_DEPTH):
        if height < 8 or width < 8:
            raise ValueError(f"image size must be at least 8x8; got {height}x{width}")
        self.model, self.height, self.width, self.max_depth = model, int(height), int(width), float(max_depth)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        self._gl = _gl_context_class()(self.width, self.height)
        self._gl.make_current()
        _hook_exit()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        _LIVE.add(self)
        self._rgb = np.empty((self.height, self.width, 3), np.uint8)
        self._depth = np.empty((self.height, self.width), np.float32)
        # Reversed-z depth map (1 at znear, 0 at zfar): z = d' / (raw + c'), with glFrustum's
        # c = -(f+n)/(f-n), d = -2fn/(f-n) remapped by reversed z to c' = -c/2 - 1/2, d' = -d/2.
        ext = model.stat.extent
        n, f = np.float32(model.vis.map.znear * ext), np.float32(model.vis.map.zfar * ext)
        c, d = -(f + n) / (f - n), -(np.float32(2) * f * n) / (f - n)
        self._c, self._d = float(np.float32(-0.5) * c - np.float32(0.5)), float(np.float32(-0.5) * d)

    def _camera_id(self, camera: str | int) -> int:
        cid = camera if isinstance(camera, int) else mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if not 0 <= cid < self.model.ncam:
            raise ValueError(f"camera must name one of the model's {self.model.ncam} cameras; got {camera!r}")
        return cid

    def render(
        self, data: mujoco.MjData, camera: str | int, depth: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB ``[H, W, 3]`` uint8 and z-depth ``[H, W]`` float32 m (0 = no measurement), top row first."""
        self._gl.make_current()
        self._cam.fixedcamid = self._camera_id(camera)
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._con)
        mujoco.mjr_readPixels(self._rgb, self._depth if depth else None, self._rect, self._con)
        rgb = self._rgb[::-1].copy()
        if not depth:
            return rgb, None
        raw = self._depth[::-1].astype(np.float64)
        with np.errstate(divide="ignore"):
            z = self._d / (raw + self._c)
        z[(raw <= 0.0) | ~np.isfinite(z) | (z > self.max_depth)] = 0.0
        return rgb, z.astype(np.float32)

    def segmentation(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        """Geom id per pixel ``[H, W]`` int32 (-1 = background), top row first."""
        self._gl.make_current()
        self._cam.fixedcamid = self._camera_id(camera)
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        flags = self._scene.flags.copy()
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(self._rect, self._scene, self._con)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        finally:
            np.copyto(self._scene.flags, flags)
        img = self._rgb[::-1].astype(np.int64)
        segid = img[..., 0] + (img[..., 1] << 8) + (img[..., 2] << 16)  # segid + 1, 0 = background
        lut = np.full(self._scene.ngeom + 1, -1, np.int64)
        for i in range(self._scene.ngeom):
            g = self._scene.geoms[i]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return lut[np.clip(segid, 0, self._scene.ngeom)].astype(np.int32)

    def close(self) -> None:
        if getattr(self, "_con", None) is not None:
            if getattr(self, "_gl", None) is not None:
                self._gl.make_current()  # GL objects are freed in their own context
            self._con.free()
            self._con = None
        if getattr(self, "_gl", None) is not None:
            try:
                self._gl.free()
            except Exception:  # noqa: BLE001 - EGL teardown at interpreter exit is best effort
                pass
            self._gl = None

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

