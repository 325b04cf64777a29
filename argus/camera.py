"""The canonical camera: the one fixed virtual viewpoint every observation is re-rendered from."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from argus.checks import check_image_size, check_intrinsics, check_rigid, check_shape
from argus.geometry import intrinsics_from_fov, look_at, pose_from_axis_angle

__all__ = ["CanonicalCamera"]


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

    Orthographic cameras store pixels per metre in ``fx, fy`` (u = fx x + cx), as in RVT's
    virtual views; their depth is z along the optical axis like the perspective ones.

    Args:
        T_world_cam: ``[4, 4]`` rigid camera-to-world pose (OpenCV axes).
        K: ``[3, 3]`` intrinsics for ``image_size``.
        image_size: ``(H, W)`` of the rendered canonical image.
        orthographic: projection model.
        learnable: make pose and focal length trainable.
    """

    def __init__(
        self,
        T_world_cam: Tensor,
        K: Tensor,
        image_size: tuple[int, int],
        orthographic: bool = False,
        learnable: bool = False,
    ) -> None:
        super().__init__()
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
    ) -> CanonicalCamera:
        """Perspective camera at ``eye`` looking at ``target``; ``fov_deg`` is the vertical field of view."""
        h, w = check_image_size(image_size)
        if not 0.0 < float(fov_deg) < 180.0:
            raise ValueError(f"fov_deg must be in (0, 180) degrees; got {fov_deg}")
        T = cls._pose(eye, target, up)
        return cls(T, intrinsics_from_fov(fov_deg, (h, w)), (h, w), orthographic=False, learnable=learnable)

    @classmethod
    def orthographic_look_at(
        cls,
        eye: Sequence[float] | Tensor,
        target: Sequence[float] | Tensor,
        up: Sequence[float] | Tensor = (0.0, 0.0, 1.0),
        extent: float | tuple[float, float] = 1.0,
        image_size: tuple[int, int] = (224, 224),
        learnable: bool = False,
    ) -> CanonicalCamera:
        """Orthographic camera; ``extent`` is the (height, width) in metres the image covers
        (one number: the height, with square pixels)."""
        h, w = check_image_size(image_size)
        ext = (float(extent), float(extent) * w / h) if isinstance(extent, (int, float)) else tuple(map(float, extent))
        if len(ext) != 2 or min(ext) <= 0:
            raise ValueError(f"extent must be a positive height or (height, width) in metres; got {extent!r}")
        T = cls._pose(eye, target, up)
        K = torch.tensor([[w / ext[1], 0.0, w / 2], [0.0, h / ext[0], h / 2], [0.0, 0.0, 1.0]])
        return cls(T, K, (h, w), orthographic=True, learnable=learnable)

    @staticmethod
    def _pose(eye, target, up) -> Tensor:
        e, t, u = _vec3(eye, "eye"), _vec3(target, "target"), _vec3(up, "up")
        if float((t - e).norm()) < 1e-9:
            raise ValueError(f"eye and target must differ; both are {e.tolist()}")
        return look_at(e, t, u).float()

    @property
    def T_world_cam(self) -> Tensor:
        """``[4, 4]`` camera-to-world pose (OpenCV axes)."""
        return self.T_base @ pose_from_axis_angle(self.delta[:3], self.delta[3:])

    @property
    def K(self) -> Tensor:
        """``[3, 3]`` intrinsics for ``image_size``."""
        # Right-multiplying by diag(f_x, f_y, 1) scales the focal lengths and keeps the principal point.
        return self.K_base @ torch.diag(torch.cat([self.log_f.exp(), self.log_f.new_ones(1)]))

    def batch(self, B: int) -> tuple[Tensor, Tensor]:
        """``K [B, 3, 3]`` and ``T_world_cam [B, 4, 4]`` for a batch of size ``B``."""
        return self.K.expand(B, 3, 3), self.T_world_cam.expand(B, 4, 4)

    def extra_repr(self) -> str:
        kind = "orthographic" if self.orthographic else "perspective"
        eye = [round(float(x), 3) for x in self.T_base[:3, 3]]
        return f"{kind}, image_size={self.image_size}, eye={eye}, learnable={isinstance(self.delta, nn.Parameter)}"
