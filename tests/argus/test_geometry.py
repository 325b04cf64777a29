"""Camera geometry against closed-form cases."""

import math

import numpy as np
import pytest
import torch

from argus.camera import CanonicalCamera
from argus.geometry import (
    camera_centers, invert_rigid, look_at, make_pose, plucker_rays, pose_from_axis_angle,
    project_points, transform_points, umeyama, unproject_depth,
)


def random_pose(n: int, g: torch.Generator, dtype=torch.float64) -> torch.Tensor:
    return pose_from_axis_angle(torch.randn(n, 3, generator=g, dtype=dtype), torch.randn(n, 3, generator=g, dtype=dtype))


def test_pose_inversion_closed_form():
    g = torch.Generator().manual_seed(0)
    T = random_pose(8, g)
    Ti = invert_rigid(T)
    torch.testing.assert_close(T @ Ti, torch.eye(4, dtype=T.dtype).expand(8, 4, 4), atol=1e-12, rtol=0)
    # closed form: R^T, -R^T t
    torch.testing.assert_close(Ti[:, :3, :3], T[:, :3, :3].transpose(1, 2))
    torch.testing.assert_close(Ti[:, :3, 3], -(T[:, :3, :3].transpose(1, 2) @ T[:, :3, 3, None])[..., 0])


def test_rotation_about_z_by_90_degrees():
    T = pose_from_axis_angle(torch.tensor([0.0, 0.0, math.pi / 2], dtype=torch.float64), torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64))
    p = transform_points(T, torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64))
    torch.testing.assert_close(p, torch.tensor([[1.0, 3.0, 3.0]], dtype=torch.float64), atol=1e-12, rtol=0)


def test_look_at_is_opencv():
    # Camera at +2 z looking straight down at the origin with up = +y: z_cam = -z_world,
    # x_cam = forward x up = (0,0,-1) x (0,1,0) = (1,0,0), y_cam = z x x = (0,-1,0).
    T = look_at(torch.tensor([0.0, 0.0, 2.0]), torch.zeros(3), torch.tensor([0.0, 1.0, 0.0]))
    torch.testing.assert_close(T[:3, :3], torch.tensor([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]))
    torch.testing.assert_close(camera_centers(T), torch.tensor([0.0, 0.0, 2.0]))
    # The target projects to the principal point.
    K = torch.tensor([[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]])
    uv, z = project_points(transform_points(invert_rigid(T), torch.zeros(1, 3)), K)
    torch.testing.assert_close(uv, torch.tensor([[32.0, 24.0]]))
    torch.testing.assert_close(z, torch.tensor([2.0]))


def test_look_at_rejects_up_parallel_to_view():
    with pytest.raises(ValueError, match="up"):
        look_at(torch.tensor([0.0, 0.0, 2.0]), torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]))


def test_project_unproject_round_trip_with_pixel_centres():
    K = torch.tensor([[120.0, 0.5, 40.3], [0, 110.0, 29.7], [0, 0, 1]], dtype=torch.float64)
    depth = 0.5 + torch.rand(60, 80, dtype=torch.float64)
    P = unproject_depth(depth, K)  # [H, W, 3]
    uv, z = project_points(P.reshape(-1, 3), K)
    v, u = torch.meshgrid(torch.arange(60, dtype=torch.float64), torch.arange(80, dtype=torch.float64), indexing="ij")
    torch.testing.assert_close(uv, torch.stack([u + 0.5, v + 0.5], -1).reshape(-1, 2), atol=1e-9, rtol=0)
    torch.testing.assert_close(z, depth.reshape(-1), atol=1e-12, rtol=0)


def test_orthographic_projection():
    K = torch.tensor([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])
    uv, z = project_points(torch.tensor([[0.1, -0.2, 3.0]]), K, orthographic=True)
    torch.testing.assert_close(uv, torch.tensor([[60.0, 30.0]]))


def test_umeyama_recovers_known_sim3():
    g = torch.Generator().manual_seed(1)
    src = torch.randn(4, 10, 3, generator=g, dtype=torch.float64)
    T = random_pose(4, g)
    s = torch.rand(4, generator=g, dtype=torch.float64) * 3 + 0.1
    dst = s[:, None, None] * src @ T[:, :3, :3].transpose(1, 2) + T[:, None, :3, 3]
    s_hat, R_hat, t_hat = umeyama(src, dst)
    torch.testing.assert_close(s_hat, s)
    torch.testing.assert_close(R_hat, T[:, :3, :3])
    torch.testing.assert_close(t_hat, T[:, :3, 3])


def test_umeyama_recovers_a_known_2d_similarity():
    # image points: a rotation by 30 degrees, scale 1.2 and a shift, closed form
    g = torch.Generator().manual_seed(3)
    src = torch.randn(2, 8, 2, generator=g, dtype=torch.float64)
    a = math.radians(30.0)
    R = torch.tensor([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]], dtype=torch.float64).expand(2, 2, 2)
    t = torch.tensor([[3.0, -1.0], [0.5, 2.0]], dtype=torch.float64)
    dst = 1.2 * src @ R.transpose(1, 2) + t[:, None]
    s_hat, R_hat, t_hat = umeyama(src, dst)
    torch.testing.assert_close(s_hat, torch.full((2,), 1.2, dtype=torch.float64))
    torch.testing.assert_close(R_hat, R)
    torch.testing.assert_close(t_hat, t)


def test_umeyama_handles_reflection_case():
    # Planar points: the SVD may prefer a reflection; the result must still be a rotation.
    g = torch.Generator().manual_seed(2)
    src = torch.randn(1, 6, 3, generator=g, dtype=torch.float64)
    src[..., 2] = 0
    R = pose_from_axis_angle(torch.tensor([[0.3, -1.0, 0.2]], dtype=torch.float64), torch.zeros(1, 3, dtype=torch.float64))[:, :3, :3]
    dst = src @ R.transpose(1, 2)
    _, R_hat, _ = umeyama(src, dst)
    torch.testing.assert_close(torch.linalg.det(R_hat), torch.ones(1, dtype=torch.float64))
    torch.testing.assert_close(R_hat, R)


def test_plucker_rays_closed_form():
    K = torch.tensor([[2.0, 0, 1], [0, 2.0, 1], [0, 0, 1]])
    T = make_pose(torch.eye(3), torch.tensor([1.0, 0.0, 0.0]))
    r = plucker_rays(K, T, (2, 2))  # [6, 2, 2]
    d, m = r[:3], r[3:]
    torch.testing.assert_close(d.norm(dim=0), torch.ones(2, 2))
    # moment is o x d and orthogonal to d
    torch.testing.assert_close((d * m).sum(0), torch.zeros(2, 2), atol=1e-6, rtol=0)
    d00 = torch.nn.functional.normalize(torch.tensor([-0.25, -0.25, 1.0]), dim=0)
    torch.testing.assert_close(d[:, 0, 0], d00)
    torch.testing.assert_close(m[:, 0, 0], torch.linalg.cross(torch.tensor([1.0, 0, 0]), d00, dim=0))


def test_canonical_camera_look_at_and_gradients():
    cam = CanonicalCamera.look_at((0.0, -1.0, 1.0), (0.0, 0.0, 0.0), fov_deg=90.0, image_size=(100, 200), learnable=True)
    torch.testing.assert_close(cam.K, torch.tensor([[50.0, 0, 100], [0, 50.0, 50], [0, 0, 1]]))
    torch.testing.assert_close(camera_centers(cam.T_world_cam), torch.tensor([0.0, -1.0, 1.0]))
    (cam.K.sum() + cam.T_world_cam.sum()).backward()
    # closed form at log_f = 0: K = K_base diag(e^lx, e^ly, 1), so d(sum K)/d(lx, ly) = (fx, fy)
    torch.testing.assert_close(cam.log_f.grad, torch.tensor([50.0, 50.0]))
    assert torch.isfinite(cam.delta.grad).all() and cam.delta.grad.norm() > 0.1
    # every delta / log_f component against central differences in float64, away from zero (tanh limits active)
    cam = cam.double()
    w_K, w_T = torch.randn(3, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64), \
        torch.randn(4, 4, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    with torch.no_grad():
        cam.delta.copy_(torch.tensor([0.05, -0.03, 0.02, 0.01, 0.02, -0.01], dtype=torch.float64))
        cam.log_f.copy_(torch.tensor([0.1, -0.05], dtype=torch.float64))
    cam.zero_grad()

    def loss() -> torch.Tensor:
        return (cam.K * w_K).sum() + (cam.T_world_cam * w_T).sum()

    loss().backward()
    for p in (cam.delta, cam.log_f):
        fd = torch.zeros_like(p)
        for i in range(p.numel()):
            with torch.no_grad():
                p[i] += 1e-6
                up = loss()
                p[i] -= 2e-6
                fd[i] = (up - loss()) / 2e-6
                p[i] += 1e-6
        assert torch.isfinite(p.grad).all() and p.grad.abs().min() > 1e-6, p.grad
        torch.testing.assert_close(p.grad, fd, rtol=1e-6, atol=1e-8)
    ortho = CanonicalCamera.orthographic_look_at((0, 0, 2.0), (0, 0, 0), up=(0, 1, 0), extent=0.5, image_size=(50, 100))
    torch.testing.assert_close(ortho.K, torch.tensor([[100.0, 0, 50], [0, 100.0, 25], [0, 0, 1]]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(eye=(0, 0, 1), target=(0, 0, 1)), "eye and target"),
        (dict(eye=(0, 0, 1), target=(0, 0, 0), fov_deg=0.0), "fov_deg"),
        (dict(eye=(0, 0), target=(0, 0, 0)), "eye"),
        (dict(eye=(0, -1, 1), target=(0, 0, 0), image_size=(0, 10)), "image_size"),
        (dict(eye=(0, -1, 1), target=(0, 0, float("nan"))), "target"),
    ],
)
def test_canonical_camera_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CanonicalCamera.look_at(**kwargs)


def _corner_pixels(cam: CanonicalCamera, box) -> torch.Tensor:
    from argus.camera import _box, _box_corners
    from argus.geometry import invert_rigid, project_points, transform_points

    pc = transform_points(invert_rigid(cam.T_world_cam.double()), _box_corners(_box(box)))
    uv, z = project_points(pc, cam.K.double(), orthographic=cam.orthographic)
    assert bool((z > 0).all())
    return uv


@pytest.mark.parametrize("direction", [(90.0, 75.0), (0.0, 40.0), (200.0, 25.0), (30.0, 90.0), (0.3, -0.5, 0.6)])
@pytest.mark.parametrize("mode", ["fov", "distance", "orthographic"])
def test_fit_frames_the_box_with_the_margin(direction, mode):
    box, (h, w), m = [[0.36, -0.2, 0.0], [0.64, 0.2, 0.12]], (48, 64), 0.05
    if mode == "orthographic":
        cam = CanonicalCamera.orthographic_fit(box, direction, (h, w), margin=m)
    else:
        kw = {"fov_deg": 45.0} if mode == "fov" else {"distance": 1.2}
        cam = CanonicalCamera.fit(box, direction, (h, w), margin=m, **kw)
    uv = _corner_pixels(cam, box)
    lo, hi = uv.min(0).values, uv.max(0).values
    size = torch.tensor([w, h], dtype=torch.float64)
    # every corner inside the margin, the projection centred, touching the margin in the binding axis
    assert bool((lo >= m * size - 1e-3).all() and (hi <= (1 - m) * size + 1e-3).all())
    torch.testing.assert_close((lo + hi) / 2, size / 2, atol=1e-3, rtol=0)
    assert float(((hi - lo) / ((1 - 2 * m) * size)).max()) == pytest.approx(1.0, abs=2e-3 if mode == "fov" else 1e-6)
    if mode == "fov":  # the requested field of view is kept
        assert float(cam.K[1, 1]) == pytest.approx((h / 2) / np.tan(np.radians(22.5)), rel=1e-5)
    # the camera looks along -direction
    d = torch.as_tensor(direction, dtype=torch.float64)
    if d.numel() == 2:
        a, e = torch.deg2rad(d)
        d = torch.stack([e.cos() * a.cos(), e.cos() * a.sin(), e.sin()])
    torch.testing.assert_close(cam.T_world_cam[:3, 2].double(), -d / d.norm(), atol=1e-5, rtol=0)


def test_fit_bad_input():
    box = [[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]]
    with pytest.raises(ValueError, match=r"workspace must be a non-empty box"):
        CanonicalCamera.fit([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5]], (0, 45))
    with pytest.raises(ValueError, match=r"workspace must be a non-empty box"):
        CanonicalCamera.orthographic_fit([[0.2, 0.2, 0.2], [0.2, 0.2, 0.2]], (0, 45))
    with pytest.raises(ValueError, match=r"workspace must be \[\[x0, y0, z0\], \[x1, y1, z1\]\]"):
        CanonicalCamera.fit([0.0, 1.0], (0, 45))
    with pytest.raises(ValueError, match=r"distance must put the camera outside the workspace box"):
        CanonicalCamera.fit(box, (0, 45), distance=0.2)  # the eye would be inside the box
    with pytest.raises(ValueError, match=r"direction must be a non-zero 3-vector"):
        CanonicalCamera.fit(box, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"margin must be in \[0, 0.45\]"):
        CanonicalCamera.fit(box, (0, 45), margin=0.5)
    with pytest.raises(ValueError, match=r"give fov_deg or distance, not both"):
        CanonicalCamera.fit(box, (0, 45), fov_deg=40.0, distance=2.0)
    with pytest.raises(ValueError, match=r"fov_deg must be in \(0, 180\)"):
        CanonicalCamera.fit(box, (0, 45), fov_deg=0.0)


def test_benchmark_canonical_camera_frames_the_placement_area():
    """The bench dataset's default canonical camera (canonical=fit): the placement area fills >= 80% of the image."""
    from conftest import compose_train
    from hydra.utils import instantiate

    from argus_bench.tabletop.tasks import OBJ_X, OBJ_Y

    cfg = compose_train(["dataset=tabletop", "preprocess=argus", "output_dir=/tmp/unused"])
    cam = instantiate(cfg.canonical)
    uv = _corner_pixels(cam, [[OBJ_X[0], OBJ_Y[0], 0.0], [OBJ_X[1], OBJ_Y[1], 0.12]])
    lo, hi = uv.min(0).values, uv.max(0).values
    h, w = cam.image_size
    assert bool((lo >= 0).all()) and float(hi[0]) <= w and float(hi[1]) <= h
    assert max(float(hi[0] - lo[0]) / w, float(hi[1] - lo[1]) / h) >= 0.8


def test_rotation_angle_closed_form():
    from argus.geometry import rotation_angle_deg

    a = torch.deg2rad(torch.tensor([0.0, 30.0, 90.0, 179.0], dtype=torch.float64))
    Rz = torch.zeros(4, 3, 3, dtype=torch.float64)
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = a.cos(), -a.sin(), a.sin(), a.cos(), 1
    torch.testing.assert_close(rotation_angle_deg(Rz), torch.tensor([0.0, 30.0, 90.0, 179.0], dtype=torch.float64))
