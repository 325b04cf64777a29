"""One azimuth / elevation convention for the whole project (issue 21).

``argus.geometry.spherical_direction``: azimuth counter-clockwise from world +x seen from above,
elevation up from the xy-plane. Every place that turns (azimuth, elevation) into a camera goes
through it: ``argus.synthetic.orbit_camera``, ``argus.camera`` (``CanonicalCamera.fit``'s
``direction``), ``argus_bench.tabletop.cameras.CameraPose.from_spherical`` and
``argus_bench.raycast.synthetic_camera``.
"""

from __future__ import annotations

import math

import pytest
import torch

from argus.geometry import camera_centers, spherical_direction

S = math.sqrt(0.5)
CASES = [((0.0, 0.0), (1.0, 0.0, 0.0)), ((90.0, 0.0), (0.0, 1.0, 0.0)), ((180.0, 0.0), (-1.0, 0.0, 0.0)),
         ((-90.0, 0.0), (0.0, -1.0, 0.0)), ((0.0, 90.0), (0.0, 0.0, 1.0)), ((37.0, 90.0), (0.0, 0.0, 1.0)),
         ((45.0, 45.0), (0.5, 0.5, S)), ((90.0, -45.0), (0.0, S, -S))]
ANGLES = [(-150.0, 45.0), (-30.0, 40.0), (0.0, 40.0), (80.0, 42.0), (160.0, 44.0), (-7.0, 42.0), (123.4, 17.0)]


def test_closed_form_cases_and_batching():
    for (az, el), want in CASES:
        torch.testing.assert_close(spherical_direction(az, el), torch.tensor(want, dtype=torch.float64), atol=1e-12, rtol=0)
    az = torch.tensor([[0.0, 90.0], [180.0, 45.0]], dtype=torch.float32)
    d = spherical_direction(az, torch.tensor(45.0))  # broadcast [2, 2] with a scalar, dtype kept
    assert d.shape == (2, 2, 3) and d.dtype == torch.float32
    torch.testing.assert_close(d.norm(dim=-1), torch.ones(2, 2))
    torch.testing.assert_close(d[0, 1], torch.tensor([0.0, S, S]), atol=1e-6, rtol=0)
    # differentiable: d/d(az) of x at el = 0 is -sin(az) * pi / 180
    a = torch.tensor(30.0, dtype=torch.float64, requires_grad=True)
    spherical_direction(a, 0.0)[0].backward()
    assert a.grad == pytest.approx(-0.5 * math.pi / 180, rel=1e-12)
    with pytest.raises(ValueError, match=r"azimuth_deg and elevation_deg must be finite"):
        spherical_direction(float("nan"), 0.0)


@pytest.mark.parametrize(("az", "el"), ANGLES)
def test_the_four_call_sites_agree(az, el):
    from argus.camera import CanonicalCamera, _view_direction
    from argus.synthetic import orbit_camera
    from argus_bench.tabletop.cameras import CameraPose
    from argus_bench.raycast import synthetic_camera

    want = spherical_direction(az, el)
    target = torch.tensor([0.1, -0.2, 0.05], dtype=torch.float64)
    eye = camera_centers(orbit_camera(az, el, 1.3, tuple(target.tolist()))).double()
    torch.testing.assert_close((eye - target) / 1.3, want, atol=1e-6, rtol=0)
    pose = CameraPose.from_spherical(az, el, 0.7, target.tolist())
    torch.testing.assert_close((torch.tensor(pose.eye, dtype=torch.float64) - target) / 0.7, want, atol=1e-12, rtol=0)
    _, T = synthetic_camera(az, el, radius=0.9)
    torch.testing.assert_close(camera_centers(T).double() / 0.9, want, atol=1e-6, rtol=0)
    torch.testing.assert_close(_view_direction((az, el)), want, atol=1e-12, rtol=0)
    # the canonical camera looks along -direction at the box it frames
    box = [[0.3, -0.2, 0.0], [0.7, 0.2, 0.1]]
    cam = CanonicalCamera.fit(box, (az, el), image_size=(32, 32), fov_deg=45.0)
    off = camera_centers(cam.T_world_cam).double() - torch.tensor([0.5, 0.0, 0.05], dtype=torch.float64)
    torch.testing.assert_close(off / off.norm(), want, atol=1e-6, rtol=0)


def test_benchmark_azimuth_round_trip_and_the_demo_cameras_did_not_move():
    from argus.synthetic import orbit_camera
    from argus_bench.tabletop.cameras import CameraPose

    for az, el in ANGLES:
        assert CameraPose.from_spherical(az, el, 0.65).spherical() == pytest.approx((az, el, 0.65))
    # orbit_camera's azimuth used to start at -y (eye = t + d (sin az cos el, -cos az cos el, sin el));
    # the demo's cameras, now at -150 / -30, are where -60 / +60 put them before
    t = torch.tensor([0.0, 0.0, 0.05], dtype=torch.float64)
    for new, old, el, d in ((-150.0, -60.0, 45.0, 1.0), (-30.0, 60.0, 40.0, 1.1)):
        a, e = math.radians(old), math.radians(el)
        before = t + d * torch.tensor([math.sin(a) * math.cos(e), -math.cos(a) * math.cos(e), math.sin(e)], dtype=torch.float64)
        torch.testing.assert_close(camera_centers(orbit_camera(new, el, d)).double(), before, atol=1e-6, rtol=0)
