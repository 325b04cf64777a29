"""The faults a real robot meets, applied to what the POLICY receives (the simulator's cameras stay put).

Four fault models, each with levels ("severities", counted from 1; level 0 = no fault, a clean run):

- ``extrinsic`` (a bumped camera): each camera's ``T_world_cam`` rotated by exactly ``rotation_deg`` about a
  uniformly random axis through the camera centre (world frame) and its centre moved by exactly
  ``translation_cm`` in a uniformly random direction; fixed for the episode, cameras independent.
- ``intrinsic``: each camera's focal lengths ``fx, fy`` scaled by ``1 + s delta`` with a random sign s per
  camera (principal point kept), fixed for the episode.
- ``depth``: a structured-light / active-stereo sensor (:class:`DepthSensor`, the Intel RealSense D435):
  z^2 noise on the datasheet's RMS curve times the level's ``noise`` multiple, 1 mm quantisation, and the
  pixels such a sensor leaves empty (depth 0): discontinuities, stereo occlusion shadows, the left invalid
  band, out-of-range depth and blob-shaped holes (``holes``: the fraction of the image). Drawn afresh every
  step (sensor noise is per frame).
- ``dropout``: one camera (drawn per episode) loses image and depth for a ``fraction`` of the steps, in
  bursts of ``burst_steps`` (1.0 = the whole episode): the view is black (all-zero uint8) with zero depth;
  its calibration stays known.

A :class:`Fault` is built from config (:func:`make_fault`); ``fault.draw(rng)`` gives an episode's
:class:`FaultEpisode` (what was drawn: the perturbed calibration, the dropped camera, the per-step seed) and
``episode.apply(obs, step)`` the observation the policy sees at ``step``. :func:`episode_rng` seeds each
episode's stream from its ``(object_seed, camera_seed)`` and the fault's tag, apart from the policy's
sampling noise (``evaluate_policy`` seeds that from ``SeedSequence([object_seed, camera_seed])``), so the
same episode always meets the same fault whatever the batching, and level 0 leaves every episode as it was.

The geometric functions are torch and batched (:func:`perturb_poses`, :func:`scale_focals`,
:func:`corrupt_depth`): the training augmentation of the ``dp_argus_robust`` row applies the same ones.
Observations follow :mod:`argus_bench.env`: ``observation.images.<cam>`` uint8 ``[H, W, 3]``,
``observation.depth.<cam>`` float32 ``[H, W]`` metres (0 = no measurement), ``camera.<cam>.T_world_cam``
float32 ``[16]`` and ``camera.<cam>.K`` float32 ``[9]`` (row-major).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from argus.geometry import pose_from_axis_angle
from argus.schema import K_key, T_key, depth_key, image_key

from argus_bench.cameras import CAMERA_NAMES

__all__ = ["FAULTS", "FAULT_TAG", "DepthSensor", "Fault", "FaultEpisode", "ExtrinsicFault", "IntrinsicFault", "DepthFault",
           "DropoutFault", "make_fault", "fault_from_config", "episode_rng", "perturb_poses", "scale_focals",
           "corrupt_depth", "depth_rms", "discontinuities", "stereo_shadow", "blob_holes", "random_directions"]

FAULTS = ("none", "extrinsic", "intrinsic", "depth", "dropout")
"""The fault names ``configs/fault/<name>.yaml`` and :func:`make_fault` know."""

FAULT_TAG = 8675309
"""Mixed into every fault's seed, so a fault's stream never coincides with the policy's (``SeedSequence([so, sc])``)."""


def episode_rng(object_seed: int, camera_seed: int, name: str) -> np.random.Generator:
    """The random stream of fault ``name`` in the episode ``(object_seed, camera_seed)``."""
    return np.random.default_rng(np.random.SeedSequence([int(object_seed), int(camera_seed), FAULT_TAG, *map(ord, name)]))


def _generator(seed: int, *more: int) -> torch.Generator:
    """A CPU torch generator for one (episode, step, ...) from a 64-bit seed."""
    s = int(np.random.SeedSequence([int(seed), *map(int, more)]).generate_state(1, np.uint64)[0])
    return torch.Generator().manual_seed(s & ((1 << 63) - 1))


def _rand(fn, shape: Sequence[int], like: Tensor, generator: torch.Generator | None) -> Tensor:
    """``torch.randn``/``torch.rand`` on ``like``'s device and dtype: from ``generator`` (CPU, reproducible) when given,
    else the global RNG of that device (the training augmentation)."""
    if generator is None:
        return fn(*shape, device=like.device, dtype=like.dtype)
    return fn(*shape, generator=generator, dtype=like.dtype, device=generator.device).to(like.device)


# ----------------------------------------------------------------------------------------- geometry faults
def random_directions(n: int, like: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """``[n, 3]`` unit vectors uniform on the sphere (normalised Gaussians)."""
    v = _rand(torch.randn, (n, 3), like, generator)
    return v / v.norm(dim=-1, keepdim=True).clamp(min=1e-12)


def perturb_poses(T_world_cam: Tensor, rotation_rad: Tensor | float, translation_m: Tensor | float,
                  generator: torch.Generator | None = None) -> Tensor:
    """A bumped camera: each pose rotated about a random axis through its centre and moved in a random direction.

    ``T' = [R_d R | c + d u]`` with ``R_d`` the rotation by ``rotation_rad`` about a uniform axis (world frame),
    ``u`` a uniform direction: the relative rotation ``R' R^T`` has angle exactly ``rotation_rad`` and the centre
    moves exactly ``translation_m``.

    Args:
        T_world_cam: ``[N, 4, 4]`` camera-to-world poses.
        rotation_rad, translation_m: ``[N]`` or scalars (radians, metres).
        generator: CPU generator (reproducible draws) or None (the device's global RNG).
    Returns:
        ``[N, 4, 4]``.
    """
    N = T_world_cam.shape[0]
    theta = torch.as_tensor(rotation_rad, dtype=T_world_cam.dtype, device=T_world_cam.device).expand(N)
    d = torch.as_tensor(translation_m, dtype=T_world_cam.dtype, device=T_world_cam.device).expand(N)
    axis = random_directions(N, T_world_cam, generator)
    move = random_directions(N, T_world_cam, generator)
    D = pose_from_axis_angle(axis * theta[:, None], torch.zeros_like(axis))  # rotation only, about the origin
    out = T_world_cam.clone()
    out[:, :3, :3] = D[:, :3, :3] @ T_world_cam[:, :3, :3]
    out[:, :3, 3] = T_world_cam[:, :3, 3] + d[:, None] * move
    return out


def scale_focals(K: Tensor, factor: Tensor | float) -> Tensor:
    """``K [N, 3, 3]`` with ``fx, fy`` multiplied by ``factor [N]`` (or a scalar); principal point and skew kept."""
    f = torch.as_tensor(factor, dtype=K.dtype, device=K.device).expand(K.shape[0])
    out = K.clone()
    out[:, 0, 0] = K[:, 0, 0] * f
    out[:, 1, 1] = K[:, 1, 1] * f
    return out


# ----------------------------------------------------------------------------------------- the depth sensor
@dataclass(frozen=True)
class DepthSensor:
    """An active-stereo depth camera, by default the Intel RealSense D435 (D400 series datasheet, rev. 0.9+,
    section "Depth Quality Metrics": ``depth RMS error = distance^2 x subpixel / (focal_px x baseline)`` and
    "Invalid Depth Band": ``HRES x baseline / (2 Z tan(HFOV / 2))`` pixels at the left of the depth image).

    The noise is the sensor's own (its focal length in its 848 px-wide depth stream, HFOV ~87 deg:
    ``focal_px = 424 / tan(43.5 deg) = 446.8``): ``rms(z) = z^2 x 0.08 / (446.8 x 0.05 m)`` = 1.12 mm at
    0.56 m and 2.29 mm at 0.8 m, the tabletop's working range. The invalid pixels are geometry, so they are
    computed in the *simulated* camera's pixels (its ``K``): a baseline seen at depth z spans ``fx b / z`` of them.

    Attributes:
        baseline_m: stereo baseline (D435: 50 mm); the right imager sits at +x of the (left, reference) camera.
        subpixel: the stereo matcher's RMS disparity error in sensor pixels (datasheet: 0.08).
        hres, hfov_deg: the depth stream the noise is quoted for (848 px, 87 deg).
        quantum_m: depth unit of the stream (1 mm: the D400 default depth scale 0.001).
        min_range_m, max_range_m: outside this, no measurement (D435 Min-Z ~0.28 m at 848 x 480).
        edge_rel: a pixel is lost at a discontinuity where a neighbour is nearer by a jump in inverse depth
            beyond the surface's own slope of more than this fraction of its own inverse depth (0.03: a 1.8 cm
            step at 0.6 m), see :func:`discontinuities`.
        window_px: the matcher's correlation window (sensor px); discontinuities are dilated by its half-width
            converted to image pixels (``floor(window_px / 2 * fx / focal_px)``: 0 at 64 px images, 1 at 128).
        invalid_band: drop the left band the right imager does not see.
        hole_size: correlation length of the random holes, a fraction of the image width.
    """

    baseline_m: float = 0.050
    subpixel: float = 0.08
    hres: int = 848
    hfov_deg: float = 87.0
    quantum_m: float = 0.001
    min_range_m: float = 0.28
    max_range_m: float = 10.0
    edge_rel: float = 0.03
    window_px: int = 7
    invalid_band: bool = True
    hole_size: float = 0.06

    def __post_init__(self) -> None:
        pos = {"baseline_m": self.baseline_m, "subpixel": self.subpixel, "hres": self.hres, "hfov_deg": self.hfov_deg,
               "quantum_m": self.quantum_m, "max_range_m": self.max_range_m, "edge_rel": self.edge_rel,
               "hole_size": self.hole_size}
        for k, v in pos.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < math.inf:
                raise ValueError(f"fault.sensor.{k} must be a positive finite number; got {v!r}")
        if not 0 <= self.min_range_m < self.max_range_m:
            raise ValueError(f"fault.sensor.min_range_m must be in [0, max_range_m={self.max_range_m}); got {self.min_range_m}")
        if not self.hfov_deg < 180 or int(self.window_px) < 1:
            raise ValueError(f"fault.sensor.hfov_deg must be < 180 and window_px >= 1; got {self.hfov_deg}, {self.window_px}")

    @property
    def focal_px(self) -> float:
        """The sensor's focal length in its own pixels: ``0.5 hres / tan(hfov / 2)``."""
        return 0.5 * self.hres / math.tan(math.radians(self.hfov_deg) / 2)

    def rms(self, z: Tensor) -> Tensor:
        """Depth RMS error (metres) at depth ``z`` (metres), the datasheet's curve."""
        return z * z * (self.subpixel / (self.focal_px * self.baseline_m))


def depth_rms(z: Tensor, sensor: DepthSensor | None = None) -> Tensor:
    """:meth:`DepthSensor.rms` of the default sensor (the D435)."""
    return (sensor or DepthSensor()).rms(z)


def _valid(depth: Tensor) -> Tensor:
    return torch.isfinite(depth) & (depth > 0)


def _shift(x: Tensor, dim: int, k: int, fill: float | bool) -> Tensor:
    """``y[..., i, ...] = x[..., i + k, ...]`` along ``dim`` (-1 or -2), ``fill`` past the border."""
    n = x.shape[dim]
    body = x.narrow(dim, max(k, 0), n - abs(k))
    pad = torch.full_like(x.narrow(dim, 0, abs(k)), fill)
    return torch.cat([body, pad] if k > 0 else [pad, body], dim=dim)


def discontinuities(depth: Tensor, sensor: DepthSensor, fx: Tensor) -> Tensor:
    """``[N, H, W]`` bool: pixels a window-based stereo matcher loses at depth discontinuities.

    ``depth [N, H, W]`` metres (0 = none), ``fx [N]`` the image's focal length in pixels. Pixel p is lost when a
    4-neighbour q is nearer by a jump in inverse depth that the surface's own slope (p's difference to its
    opposite neighbour) does not explain by more than ``edge_rel`` times p's inverse depth: the background side of
    every step, where the matching window straddles the nearer surface (a matcher's foreground fattening). A plane
    is never flagged (its inverse depth is affine in the pixel, the slope explains every difference), oblique table
    surfaces included. The flags are dilated by the window's half-width in image pixels (``floor(window_px / 2 *
    fx / focal_px)``: 0 for 64 px images, whose pixels are ~6 sensor pixels, 1 for 128 px).
    """
    ok = _valid(depth)
    inv = torch.where(ok, 1.0 / depth.clamp(min=1e-6), torch.zeros_like(depth))
    flag = torch.zeros_like(ok)
    for dim in (-1, -2):
        for k in (1, -1):  # q = p + k, p' = p - k
            q, q_ok = _shift(inv, dim, k, 0.0), _shift(ok, dim, k, False)
            o, o_ok = _shift(inv, dim, -k, 0.0), _shift(ok, dim, -k, False)
            slope = torch.where(o_ok, (inv - o).abs(), torch.zeros_like(inv))
            flag |= q_ok & ((q - inv) - slope > sensor.edge_rel * inv)
    r = int(math.floor(sensor.window_px / 2 * float(fx.max()) / sensor.focal_px)) if fx.numel() else 0
    if r > 0:  # a window centred within r pixels of an edge straddles it
        flag = F.max_pool2d(flag[:, None].float(), 2 * r + 1, stride=1, padding=r)[:, 0].bool()
    return flag & ok


def stereo_shadow(depth: Tensor, sensor: DepthSensor, fx: Tensor) -> Tensor:
    """``[N, H, W]`` bool: background the right imager cannot see (occluded by nearer surfaces), and with
    ``sensor.invalid_band`` the left band outside its view.

    With the right imager at +x by the baseline b, a point at depth z seen at column u appears at ``u - fx b / z``
    in the right image. Pixel p is occluded when a pixel q, s columns to its right, has a disparity larger by more
    than ``s - 1/2`` (q's left edge lands left of p): a shadow ``fx b (1/z_near - 1/z_far)`` pixels wide at the
    left of each nearer surface, as the D400 datasheet shows. Vectorised over pixels, a loop over shifts only.
    """
    ok = _valid(depth)
    N, H, W = depth.shape
    disp = torch.where(ok, fx[:, None, None] * sensor.baseline_m / depth.clamp(min=1e-6), torch.zeros_like(depth))
    shadow = torch.zeros_like(ok)
    spread = float((disp.amax((-1, -2)) - torch.where(ok, disp, torch.full_like(disp, math.inf)).amin((-1, -2))).clamp(min=0).max()) if bool(ok.any()) else 0.0
    for s in range(1, min(W - 1, int(math.ceil(spread + 0.5))) + 1):
        nearer = (disp[..., s:] - disp[..., :-s] > s - 0.5) & ok[..., s:]
        shadow[..., :-s] |= nearer
    if sensor.invalid_band:
        u = torch.arange(W, device=depth.device, dtype=depth.dtype) + 0.5
        shadow |= (u - disp) < 0
    return shadow & ok


def blob_holes(shape: Sequence[int], fraction: Tensor | float, size_px: float, like: Tensor,
               generator: torch.Generator | None = None) -> Tensor:
    """``[N, H, W]`` bool: random holes shaped as blobs, exactly ``round(fraction H W)`` pixels per image.

    A coarse Gaussian field (one value per ``size_px`` pixels, bilinearly upsampled: smooth, blobs about
    ``size_px`` across) is thresholded at its per-image ``1 - fraction`` quantile: the holes are the highest
    ``k`` pixels (ties broken by a tiny independent noise), so the fraction is exact and the shapes are blobs,
    not salt noise. ``fraction [N]`` or a scalar in [0, 1].
    """
    N, H, W = (int(s) for s in shape)
    frac = torch.as_tensor(fraction, dtype=like.dtype, device=like.device).expand(N)
    gh, gw = max(2, int(math.ceil(H / size_px)) + 1), max(2, int(math.ceil(W / size_px)) + 1)
    coarse = _rand(torch.randn, (N, 1, gh, gw), like, generator)
    field_ = F.interpolate(coarse, size=(H, W), mode="bilinear", align_corners=True)[:, 0]
    field_ = field_ + 1e-4 * _rand(torch.randn, (N, H, W), like, generator)
    k = (frac * H * W).round().long().clamp(0, H * W)  # [N]
    order = field_.flatten(1).sort(dim=1, descending=True).values  # [N, H*W]
    thr = order.gather(1, (k - 1).clamp(min=0)[:, None])  # the k-th highest value
    return (field_.flatten(1) >= thr).view(N, H, W) & (k > 0)[:, None, None]


def corrupt_depth(depth: Tensor, K: Tensor, noise: Tensor | float, holes: Tensor | float,
                  sensor: DepthSensor | None = None, generator: torch.Generator | None = None) -> Tensor:
    """What the sensor returns for true depth ``depth [N, H, W]`` (metres, 0 = none) seen with ``K [N, 3, 3]``.

    1. Invalid (0): discontinuities (:func:`discontinuities`), stereo shadows and the left band
       (:func:`stereo_shadow`), depth outside ``[min_range_m, max_range_m]``, and blob holes (:func:`blob_holes`,
       ``holes [N]`` or a scalar: the fraction of each image), all found on the true depth.
    2. Elsewhere: ``z + noise x rms(z) x n``, n ~ N(0, 1) per pixel (``noise [N]`` or a scalar: the multiple of the
       datasheet's curve), quantised to ``quantum_m`` (1 mm).
    Returns ``[N, H, W]`` in ``depth``'s dtype, every value finite, 0 where there is no measurement.
    """
    sensor = sensor or DepthSensor()
    N, H, W = depth.shape
    ok = _valid(depth)
    z = torch.where(ok, depth, torch.zeros_like(depth))
    fx = K[:, 0, 0].to(depth.dtype)
    bad = discontinuities(z, sensor, fx) | stereo_shadow(z, sensor, fx)
    bad |= (z < sensor.min_range_m) | (z > sensor.max_range_m)
    bad |= blob_holes((N, H, W), holes, sensor.hole_size * W, depth, generator)
    m = torch.as_tensor(noise, dtype=depth.dtype, device=depth.device).expand(N)
    noisy = z + m[:, None, None] * sensor.rms(z) * _rand(torch.randn, (N, H, W), depth, generator)
    q = torch.round(noisy / sensor.quantum_m) * sensor.quantum_m
    keep = ok & ~bad & (q > 0)
    return torch.where(keep, q, torch.zeros_like(q))


# ----------------------------------------------------------------------------------------- faults per episode
@dataclass
class FaultEpisode:
    """What one episode's fault drew; :meth:`apply` turns an env observation into what the policy sees.

    Attributes:
        name: the fault's name.
        cameras: the camera names it acts on.
        fault: the :class:`Fault` that drew it (its level, sensor, ...).
        focal_scale: ``{cam: 1 +- delta}`` (``intrinsic``), else empty.
        dropped: the camera that fails (``dropout``), else None.
        seed: the seed of the episode's draws (``extrinsic``'s bump, regenerated identically at every step;
            ``depth`` noise and holes and ``dropout``'s bursts, per step).
    """

    name: str
    cameras: tuple[str, ...]
    fault: Fault
    focal_scale: dict[str, float] = field(default_factory=dict)
    dropped: str | None = None
    seed: int = 0

    def apply(self, obs: Mapping[str, np.ndarray], step: int) -> dict[str, np.ndarray]:
        """``obs`` (one env's, unbatched) at control step ``step`` (0 = right after reset) -> a new dict; ``obs``
        itself is not modified."""
        return self.fault.apply(self, obs, int(step))

    def summary(self) -> dict[str, Any]:
        """What was drawn, for the results file (JSON-able)."""
        out: dict[str, Any] = {}
        if self.dropped is not None:
            out["dropped"] = self.dropped
        if self.focal_scale:
            out["focal_scale"] = dict(self.focal_scale)
        return out


class Fault:
    """Base class: one fault model at one level. Subclasses set ``name`` and implement :meth:`draw` (episode
    state) and :meth:`apply` (one observation)."""

    name = "none"

    def __init__(self, level: int, severity: Mapping[str, Any], cameras: Sequence[str] = CAMERA_NAMES) -> None:
        self.level = int(level)
        self.severity = dict(severity)
        self.cameras = tuple(cameras)

    def record(self) -> dict[str, Any]:
        """``{"name", "level", "severity"}`` as results files store it."""
        return {"name": self.name, "level": self.level, "severity": self.severity}

    def draw(self, rng: np.random.Generator) -> FaultEpisode:
        raise NotImplementedError

    def apply(self, episode: FaultEpisode, obs: Mapping[str, np.ndarray], step: int) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def episode(self, object_seed: int, camera_seed: int) -> FaultEpisode:
        """:meth:`draw` from the episode's own stream (:func:`episode_rng`)."""
        return self.draw(episode_rng(object_seed, camera_seed, self.name))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(level={self.level}, severity={self.severity})"


def _matrices(obs: Mapping[str, np.ndarray], key: str, n: int) -> Tensor:
    return torch.from_numpy(np.asarray(obs[key], dtype=np.float64).reshape(n, n))


class ExtrinsicFault(Fault):
    """A bumped camera: :func:`perturb_poses` by ``rotation_deg`` and ``translation_cm``, per camera, per episode."""

    name = "extrinsic"

    def __init__(self, level: int, severity: Mapping[str, Any], cameras: Sequence[str] = CAMERA_NAMES) -> None:
        super().__init__(level, severity, cameras)
        self.rotation_rad = math.radians(_number(severity, "rotation_deg"))
        self.translation_m = _number(severity, "translation_cm") / 100.0

    def draw(self, rng: np.random.Generator) -> FaultEpisode:
        return FaultEpisode(self.name, self.cameras, self, seed=int(rng.integers(1 << 62)))

    def apply(self, episode: FaultEpisode, obs: Mapping[str, np.ndarray], step: int) -> dict[str, np.ndarray]:
        # the same seed at every step: the same axes and directions, one fixed bump per camera for the episode
        T = torch.stack([_matrices(obs, T_key(c), 4) for c in self.cameras])
        T2 = perturb_poses(T, self.rotation_rad, self.translation_m, _generator(episode.seed))
        out = dict(obs)
        for i, c in enumerate(self.cameras):
            out[T_key(c)] = T2[i].numpy().astype(np.float32).reshape(16)
        return out


class IntrinsicFault(Fault):
    """Focal lengths scaled by ``1 +- delta`` (random sign per camera), per episode."""

    name = "intrinsic"

    def __init__(self, level: int, severity: Mapping[str, Any], cameras: Sequence[str] = CAMERA_NAMES) -> None:
        super().__init__(level, severity, cameras)
        self.delta = _number(severity, "delta", upper=1.0)

    def draw(self, rng: np.random.Generator) -> FaultEpisode:
        signs = rng.choice([-1.0, 1.0], size=len(self.cameras))
        return FaultEpisode(self.name, self.cameras, self,
                            focal_scale={c: 1.0 + float(s) * self.delta for c, s in zip(self.cameras, signs)})

    def apply(self, episode: FaultEpisode, obs: Mapping[str, np.ndarray], step: int) -> dict[str, np.ndarray]:
        out = dict(obs)
        for c in self.cameras:
            K = scale_focals(_matrices(obs, K_key(c), 3)[None], episode.focal_scale[c])[0]
            out[K_key(c)] = K.numpy().astype(np.float32).reshape(9)
        return out


class DepthFault(Fault):
    """The depth sensor (:func:`corrupt_depth`) at ``noise`` x the datasheet curve with ``holes`` of each image,
    drawn afresh every step from the episode's seed."""

    name = "depth"

    def __init__(self, level: int, severity: Mapping[str, Any], cameras: Sequence[str] = CAMERA_NAMES,
                 sensor: DepthSensor | None = None) -> None:
        super().__init__(level, severity, cameras)
        self.noise = _number(severity, "noise", zero_ok=True)
        self.holes = _number(severity, "holes", zero_ok=True, upper=1.0)
        self.sensor = sensor or DepthSensor()

    def draw(self, rng: np.random.Generator) -> FaultEpisode:
        return FaultEpisode(self.name, self.cameras, self, seed=int(rng.integers(1 << 62)))

    def apply(self, episode: FaultEpisode, obs: Mapping[str, np.ndarray], step: int) -> dict[str, np.ndarray]:
        keys = [depth_key(c) for c in self.cameras]
        missing = [k for k in keys if k not in obs]
        if missing:
            raise ValueError(f"fault=depth needs depth observations (obs_mode='rgbd'); the observation lacks {missing}")
        d = torch.stack([torch.from_numpy(np.asarray(obs[k], dtype=np.float32)) for k in keys])
        K = torch.stack([_matrices(obs, K_key(c), 3).float() for c in self.cameras])
        out = dict(obs)
        noisy = corrupt_depth(d, K, self.noise, self.holes, self.sensor, _generator(episode.seed, step))
        for i, k in enumerate(keys):
            out[k] = noisy[i].numpy()
        return out


class DropoutFault(Fault):
    """One camera (drawn per episode) missing for ``fraction`` of the steps, in bursts of ``burst_steps``."""

    name = "dropout"

    def __init__(self, level: int, severity: Mapping[str, Any], cameras: Sequence[str] = CAMERA_NAMES,
                 burst_steps: int = 10) -> None:
        super().__init__(level, severity, cameras)
        self.fraction = _number(severity, "fraction", upper=1.0)
        if isinstance(burst_steps, bool) or not isinstance(burst_steps, int) or burst_steps < 1:
            raise ValueError(f"fault.burst_steps must be a positive int (steps per dropout burst); got {burst_steps!r}")
        self.burst_steps = burst_steps

    def draw(self, rng: np.random.Generator) -> FaultEpisode:
        cam = self.cameras[int(rng.integers(len(self.cameras)))]
        return FaultEpisode(self.name, self.cameras, self, dropped=cam, seed=int(rng.integers(1 << 62)))

    def missing(self, episode: FaultEpisode, step: int) -> bool:
        """Whether the dropped camera is out at ``step``: each burst of ``burst_steps`` steps is out with
        probability ``fraction`` (always at 1.0)."""
        if self.fraction >= 1.0:
            return True
        u = np.random.default_rng(np.random.SeedSequence([episode.seed, int(step) // self.burst_steps])).random()
        return bool(u < self.fraction)

    def apply(self, episode: FaultEpisode, obs: Mapping[str, np.ndarray], step: int) -> dict[str, np.ndarray]:
        if not self.missing(episode, step):
            return dict(obs)
        out = dict(obs)
        c = episode.dropped
        out[image_key(c)] = np.zeros_like(np.asarray(obs[image_key(c)]))
        if depth_key(c) in obs:
            out[depth_key(c)] = np.zeros_like(np.asarray(obs[depth_key(c)], dtype=np.float32))
        return out


_CLASSES: dict[str, type[Fault]] = {"extrinsic": ExtrinsicFault, "intrinsic": IntrinsicFault, "depth": DepthFault,
                                    "dropout": DropoutFault}
_KEYS = {"extrinsic": ("translation_cm", "rotation_deg"), "intrinsic": ("delta",), "depth": ("noise", "holes"),
         "dropout": ("fraction",)}
"""The keys each fault's severity entries hold (``configs/fault/<name>.yaml``)."""


def _number(severity: Mapping[str, Any], key: str, zero_ok: bool = False, upper: float = math.inf) -> float:
    v = severity.get(key)
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and (0 <= v if zero_ok else 0 < v) and v <= upper
    if not ok:
        lo = "0 <=" if zero_ok else "0 <"
        raise ValueError(f"fault.severities entry {key} must be a number with {lo} {key} <= {upper}; got {v!r}")
    return float(v)


def make_fault(name: str, severity: int, severities: Sequence[Mapping[str, Any]], cameras: Sequence[str] = CAMERA_NAMES,
               **options: Any) -> Fault | None:
    """The fault ``name`` at level ``severity`` (entry ``severity`` of ``severities``, counted from 1); None for
    level 0 or ``name="none"`` (no fault: a clean run).

    ``options``: ``sensor`` (a dict of :class:`DepthSensor` fields) for ``depth``, ``burst_steps`` for ``dropout``.
    Raises ``ValueError`` naming the config key (``fault.name``, ``fault.severity``, ``fault.severities``, ...).
    """
    if name not in FAULTS:
        raise ValueError(f"fault.name must be one of {list(FAULTS)}; got {name!r}")
    if isinstance(severity, bool) or not isinstance(severity, (int, np.integer)):
        raise ValueError(f"fault.severity must be an int (0 = no fault, k = entry k of fault.severities); got {severity!r}")
    if not isinstance(severities, Sequence) or isinstance(severities, (str, bytes)) or not all(isinstance(s, Mapping) for s in severities):
        raise ValueError(f"fault.severities must be a list of entries (mappings of {list(_KEYS.get(name, ()))}); got {severities!r}")
    n = len(severities)
    if not 0 <= int(severity) <= n:
        raise ValueError(f"fault.severity must be in 0..{n} for fault={name} (0 = no fault, k = entry k of its {n} "
                         f"severities); got {severity}")
    if name == "none" or int(severity) == 0:
        return None
    entry = dict(severities[int(severity) - 1])
    extra = sorted(set(entry) - set(_KEYS[name]))
    if extra:
        raise ValueError(f"fault.severities entry {int(severity)} of fault={name} takes {list(_KEYS[name])}; got unknown keys {extra}")
    kwargs: dict[str, Any] = {}
    if name == "depth":
        sensor = dict(options.pop("sensor", None) or {})
        unknown = sorted(set(sensor) - set(DepthSensor.__dataclass_fields__))
        if unknown:
            raise ValueError(f"fault.sensor has unknown keys {unknown}; it takes {list(DepthSensor.__dataclass_fields__)}")
        kwargs["sensor"] = DepthSensor(**sensor)
    if name == "dropout" and "burst_steps" in options:
        kwargs["burst_steps"] = options.pop("burst_steps")
    options = {k: v for k, v in options.items() if v is not None}
    if options:
        raise ValueError(f"fault: keys {sorted(options)} are not options of fault={name}")
    return _CLASSES[name](int(severity), entry, cameras, **kwargs)


def fault_from_config(cfg: Mapping[str, Any] | None, cameras: Sequence[str] = CAMERA_NAMES) -> Fault | None:
    """:func:`make_fault` from a ``configs/fault/<name>.yaml`` node (``name``, ``severity``, ``severities``,
    options); None for no node."""
    if cfg is None:
        return None
    if not isinstance(cfg, Mapping):
        raise ValueError(f"fault must be a config node (name, severity, severities); got {cfg!r}")
    c = dict(cfg)
    for k in ("name", "severity", "severities"):
        if k not in c:
            raise ValueError(f"fault.{k} must be given (configs/fault/<name>.yaml); got a node with {sorted(c)}")
    return make_fault(c.pop("name"), c.pop("severity"), c.pop("severities"), cameras, **c)
