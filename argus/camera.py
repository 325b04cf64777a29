"""The canonical camera: the one fixed virtual viewpoint every observation is re-rendered from."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn

from argus.checks import check_image_size, check_intrinsics, check_rigid, check_shape
from argus.geometry import (
    intrinsics_from_fov, invert_rigid, look_at, pose_from_axis_angle, rotation_angle_deg, spherical_direction, transform_points,
)

__all__ = ["CanonicalCamera"]


def _box(workspace: Sequence[Sequence[float]] | Tensor) -> Tensor:
    """``[[x0, y0, z0], [x1, y1, z1]]`` -> float64 ``[2, 3]`` (a point or an inverted box is refused)."""
    try:
        b = torch.as_tensor(workspace, dtype=torch.float64)
    except (TypeError, ValueError):
        b = None
    if b is None or b.shape != (2, 3) or not bool(torch.isfinite(b).all()):
        raise ValueError(f"workspace must be [[x0, y0, z0], [x1, y1, z1]] (low and high corners, metres); got {workspace!r}")
    ext = b[1] - b[0]
    if bool((ext < 0).any()) or int((ext > 0).sum()) < 2:
        raise ValueError(f"workspace must be a non-empty box (high >= low, extent > 0 in at least two axes); got low "
                         f"{b[0].tolist()} high {b[1].tolist()}")
    return b


def _box_corners(b: Tensor) -> Tensor:
    """The 8 corners ``[8, 3]`` of a box ``[2, 3]``."""
    i = torch.tensor([[(k >> a) & 1 for a in range(3)] for k in range(8)])
    return torch.gather(b, 0, i)


def _view_direction(direction: Sequence[float] | Tensor) -> Tensor:
    """Unit vector from the box centre to the eye, from a 3-vector or ``(azimuth, elevation)`` degrees
    (:func:`argus.geometry.spherical_direction`: azimuth from +x, counter-clockwise from above)."""
    d = torch.as_tensor(direction, dtype=torch.float64)
    if d.shape == (2,) and bool(torch.isfinite(d).all()):
        d = spherical_direction(d[0], d[1])
    if d.shape != (3,) or not bool(torch.isfinite(d).all()) or float(d.norm()) < 1e-9:
        raise ValueError(f"direction must be a non-zero 3-vector (box centre -> eye) or (azimuth, elevation) in degrees; "
                         f"got {direction!r}")
    return d / d.norm()


def _fit_inputs(workspace, direction, image_size, margin) -> tuple[Tensor, Tensor, tuple[int, int], float]:
    """Checked arguments of :meth:`CanonicalCamera.fit` and its orthographic twin."""
    m = float(margin)
    if not 0.0 <= m <= 0.45:
        raise ValueError(f"margin must be in [0, 0.45] (fraction of the image per side); got {margin}")
    return _box(workspace), _view_direction(direction), check_image_size(image_size), m


def _vec3(x: Sequence[float] | Tensor, name: str) -> Tensor:
    t = torch.as_tensor(x, dtype=torch.float64)
    if t.shape != (3,) or not bool(torch.isfinite(t).all()):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z) in metres; got {x!r}")
    return t


class CanonicalCamera(nn.Module):
    """A virtual camera in the world (robot base) frame, perspective or orthographic.

    The pose is ``T_world_cam = T_base @ exp(delta)`` and the focal lengths ``f_base * exp(log_f)``;
    ``delta`` (axis-angle + translation, 6 numbers) and ``log_f`` (2 numbers) start at zero and are
    ``nn.Parameter`` when ``learnable=True``, so gradients from the renderer reach the camera.
    A learned camera stays near its base: each rotation component is bounded by ``max_rotation_deg``,
    each translation component by ``max_translation_m`` and the focal scale to ``[1/max_focal_scale,
    max_focal_scale]`` (a smooth ``m * tanh(x / m)``, the identity to first order at the start).

    Orthographic cameras store pixels per metre in ``fx, fy`` (u = fx x + cx), as in RVT's
    virtual views; their depth is z along the optical axis like the perspective ones.

    Args:
        T_world_cam: ``[4, 4]`` rigid camera-to-world pose (OpenCV axes).
        K: ``[3, 3]`` intrinsics for ``image_size``.
        image_size: ``(H, W)`` of the rendered canonical image.
        orthographic: projection model.
        learnable: make pose and focal length trainable.
        max_rotation_deg, max_translation_m, max_focal_scale: the learned camera's limits (the
            constructors ``look_at``, ``fit``, ... pass them through as keyword arguments).
    """

    def __init__(
        self,
        T_world_cam: Tensor,
        K: Tensor,
        image_size: tuple[int, int],
        orthographic: bool = False,
        learnable: bool = False,
        max_rotation_deg: float = 15.0,
        max_translation_m: float = 0.10,
        max_focal_scale: float = 1.25,
    ) -> None:
        super().__init__()
        for name, v, lo in (("max_rotation_deg", max_rotation_deg, 0.0), ("max_translation_m", max_translation_m, 0.0),
                            ("max_focal_scale", max_focal_scale, 1.0)):
            if not (math.isfinite(float(v)) and float(v) > lo):
                raise ValueError(f"{name} must be a finite number > {lo}; got {v}")
        self.limits = (math.radians(float(max_rotation_deg)), float(max_translation_m), math.log(float(max_focal_scale)))
        self.image_size = check_image_size(image_size)
        T_world_cam = torch.as_tensor(T_world_cam, dtype=torch.float32)
        K = torch.as_tensor(K, dtype=torch.float32)
        check_shape(T_world_cam, "T_world_cam", (4, 4))
        check_shape(K, "K", (3, 3))
        check_rigid(T_world_cam, "T_world_cam")
        check_intrinsics(K, "K")
        self.orthographic = bool(orthographic)
        self.register_buffer("T_base", T_world_cam.clone())
        self.register_buffer("K_base", K.clone())
        delta, log_f = torch.zeros(6), torch.zeros(2)
        if learnable:
            self.delta, self.log_f = nn.Parameter(delta), nn.Parameter(log_f)
        else:
            self.register_buffer("delta", delta)
            self.register_buffer("log_f", log_f)

    @classmethod
    def look_at(
        cls,
        eye: Sequence[float] | Tensor,
        target: Sequence[float] | Tensor,
        up: Sequence[float] | Tensor = (0.0, 0.0, 1.0),
        fov_deg: float = 60.0,
        image_size: tuple[int, int] = (224, 224),
        learnable: bool = False,
        **limits: float,
    ) -> CanonicalCamera:
        """Perspective camera at ``eye`` looking at ``target``; ``fov_deg`` is the vertical field of view."""
        h, w = check_image_size(image_size)
        if not 0.0 < float(fov_deg) < 180.0:
            raise ValueError(f"fov_deg must be in (0, 180) degrees; got {fov_deg}")
        T = cls._pose(eye, target, up)
        return cls(T, intrinsics_from_fov(fov_deg, (h, w)), (h, w), orthographic=False, learnable=learnable, **limits)

    @classmethod
    def orthographic_look_at(
        cls,
        eye: Sequence[float] | Tensor,
        target: Sequence[float] | Tensor,
        up: Sequence[float] | Tensor = (0.0, 0.0, 1.0),
        extent: float | tuple[float, float] = 1.0,
        image_size: tuple[int, int] = (224, 224),
        learnable: bool = False,
        **limits: float,
    ) -> CanonicalCamera:
        """Orthographic camera; ``extent`` is the (height, width) in metres the image covers
        (one number: the height, with square pixels)."""
        h, w = check_image_size(image_size)
        ext = (float(extent), float(extent) * w / h) if isinstance(extent, (int, float)) else tuple(map(float, extent))
        if len(ext) != 2 or min(ext) <= 0:
            raise ValueError(f"extent must be a positive height or (height, width) in metres; got {extent!r}")
        T = cls._pose(eye, target, up)
        K = torch.tensor([[w / ext[1], 0.0, w / 2], [0.0, h / ext[0], h / 2], [0.0, 0.0, 1.0]])
        return cls(T, K, (h, w), orthographic=True, learnable=learnable, **limits)

    @classmethod
    def fit(
        cls,
        workspace: Sequence[Sequence[float]] | Tensor,
        direction: Sequence[float] | Tensor,
        image_size: tuple[int, int] = (224, 224),
        fov_deg: float | None = None,
        margin: float = 0.05,
        distance: float | None = None,
        learnable: bool = False,
        **limits: float,
    ) -> CanonicalCamera:
        """Perspective camera that frames a world box: its 8 corners fill the image up to ``margin``.

        The camera looks along ``-direction`` (world z up) at the box; its principal point is set so
        the box's projection is centred, and the box touches the margin in the binding image axis.

        Args:
            workspace: ``[[x0, y0, z0], [x1, y1, z1]]`` world box to frame (metres).
            direction: box centre -> eye, a 3-vector or ``(azimuth, elevation)`` degrees (azimuth
                counter-clockwise from +x seen from above, as the benchmark's cameras).
            image_size: ``(H, W)``.
            fov_deg: vertical field of view; the distance is then solved (bisection, 1e-6 m) so the
                box just fits. None: keep ``distance`` and solve the focal length in closed form.
            margin: free fraction of the image on each side, in [0, 0.45].
            distance: eye to box centre (m) when ``fov_deg`` is None; default 1.5 x the box diagonal.
        """
        box, d, (h, w), m = _fit_inputs(workspace, direction, image_size, margin)
        centre, corners = box.mean(0), _box_corners(box)
        diag = float((box[1] - box[0]).norm())
        R = cls._pose(centre + d, centre, cls._up_for(d)).double()  # orientation only; the eye slides along d below
        local = (corners - centre) @ R[:3, :3]  # corners in the camera axes, origin at the box centre
        x, y, s = local[:, 0], local[:, 1], -local[:, 2]  # z_cam = D - s for an eye at distance D

        def spans(D: float) -> tuple[Tensor, Tensor]:
            z = D - s
            return torch.stack([(x / z).min(), (x / z).max()]), torch.stack([(y / z).min(), (y / z).max()])

        if fov_deg is None:
            D = 1.5 * diag if distance is None else float(distance)
            eye = centre + D * d
            if distance is not None and (bool(((eye >= box[0]) & (eye <= box[1])).all()) or float((D - s).min()) <= 1e-3):
                raise ValueError(f"distance must put the camera outside the workspace box, in front of every corner "
                                 f"(> {float(s.max()):.3f} m from the box centre along direction); got {distance}")
            sx, sy = spans(D)
            f = min((1 - 2 * m) * w / float(sx[1] - sx[0]), (1 - 2 * m) * h / float(sy[1] - sy[0]))
        else:
            if distance is not None:
                raise ValueError("give fov_deg or distance, not both: with fov_deg the distance is solved")
            if not 0.0 < float(fov_deg) < 180.0:
                raise ValueError(f"fov_deg must be in (0, 180) degrees; got {fov_deg}")
            f = (h / 2) / torch.tan(torch.deg2rad(torch.tensor(float(fov_deg), dtype=torch.float64)) / 2).item()

            def fits(D: float) -> bool:
                sx, sy = spans(D)
                return f * float(sx[1] - sx[0]) <= (1 - 2 * m) * w and f * float(sy[1] - sy[0]) <= (1 - 2 * m) * h

            lo, hi = float(s.max()) + 1e-6, float(s.max()) + diag
            while not fits(hi):
                hi *= 2.0
            for _ in range(200):  # the projected extent shrinks monotonically with the distance
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if fits(mid) else (mid, hi)
                if hi - lo < 1e-6:
                    break
            D = hi
            sx, sy = spans(D)
        T = R.clone()
        T[:3, 3] = centre + D * d
        cx, cy = w / 2 - f * float(sx.mean()), h / 2 - f * float(sy.mean())
        K = torch.tensor([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        return cls(T.float(), K, (h, w), orthographic=False, learnable=learnable, **limits)

    @classmethod
    def orthographic_fit(
        cls,
        workspace: Sequence[Sequence[float]] | Tensor,
        direction: Sequence[float] | Tensor,
        image_size: tuple[int, int] = (224, 224),
        margin: float = 0.05,
        learnable: bool = False,
        **limits: float,
    ) -> CanonicalCamera:
        """Orthographic twin of :meth:`fit`: square pixels, the box's projection centred and touching
        the margin in the binding axis; the eye sits one box diagonal in front of the box."""
        box, d, (h, w), m = _fit_inputs(workspace, direction, image_size, margin)
        centre, corners = box.mean(0), _box_corners(box)
        T = cls._pose(centre + d, centre, cls._up_for(d)).double()
        T[:3, 3] = centre + float((box[1] - box[0]).norm()) * d
        local = transform_points(invert_rigid(T), corners)
        lo, hi = local[:, :2].min(0).values, local[:, :2].max(0).values
        ppm = min((1 - 2 * m) * w / float(hi[0] - lo[0]), (1 - 2 * m) * h / float(hi[1] - lo[1]))
        mid = (lo + hi) / 2
        K = torch.tensor([[ppm, 0.0, w / 2 - ppm * float(mid[0])], [0.0, ppm, h / 2 - ppm * float(mid[1])], [0.0, 0.0, 1.0]])
        return cls(T.float(), K, (h, w), orthographic=True, learnable=learnable, **limits)

    @staticmethod
    def _up_for(d: Tensor) -> tuple[float, float, float]:
        # World z up, unless the camera looks (nearly) straight down or up: then image up is world +x.
        return (0.0, 0.0, 1.0) if abs(float(d[2])) < 0.999 else (1.0, 0.0, 0.0)

    @staticmethod
    def _pose(eye, target, up) -> Tensor:
        e, t, u = _vec3(eye, "eye"), _vec3(target, "target"), _vec3(up, "up")
        if float((t - e).norm()) < 1e-9:
            raise ValueError(f"eye and target must differ; both are {e.tolist()}")
        return look_at(e, t, u).float()

    @property
    def T_world_cam(self) -> Tensor:
        """``[4, 4]`` camera-to-world pose (OpenCV axes)."""
        r, t, _ = self.limits
        return self.T_base @ pose_from_axis_angle(r * torch.tanh(self.delta[:3] / r), t * torch.tanh(self.delta[3:] / t))

    @property
    def K(self) -> Tensor:
        """``[3, 3]`` intrinsics for ``image_size``."""
        # Right-multiplying by diag(f_x, f_y, 1) scales the focal lengths and keeps the principal point.
        lf = self.limits[2] * torch.tanh(self.log_f / self.limits[2])
        return self.K_base @ torch.diag(torch.cat([lf.exp(), lf.new_ones(1)]))

    def offset(self) -> dict[str, float]:
        """How far a learned camera has moved from its base: rotation (degrees), translation (metres), focal scales."""
        with torch.no_grad():
            T_rel = invert_rigid(self.T_base) @ self.T_world_cam
            fx, fy = (self.K[0, 0] / self.K_base[0, 0]).item(), (self.K[1, 1] / self.K_base[1, 1]).item()
            return {"rotation_deg": float(rotation_angle_deg(T_rel[:3, :3])), "translation_m": float(T_rel[:3, 3].norm()),
                    "focal_scale_x": fx, "focal_scale_y": fy}

    def batch(self, B: int) -> tuple[Tensor, Tensor]:
        """``K [B, 3, 3]`` and ``T_world_cam [B, 4, 4]`` for a batch of size ``B``."""
        return self.K.expand(B, 3, 3), self.T_world_cam.expand(B, 4, 4)

    def extra_repr(self) -> str:
        kind = "orthographic" if self.orthographic else "perspective"
        eye = [round(float(x), 3) for x in self.T_base[:3, 3]]
        return f"{kind}, image_size={self.image_size}, eye={eye}, learnable={isinstance(self.delta, nn.Parameter)}"
