"""Metric alignment of a reconstruction into the robot base frame (the paper's equation 1).

A learned reconstruction (VGGT) lives in its first camera's frame at an unknown scale. With the
known camera poses ``T_world_cam`` we recover the metric scale from the ratio of the real to the
predicted camera baseline and move the cloud into the world:

    s   = |t_A - t_B| / |t^pred_A - t^pred_B|          (A, B: the largest real baseline)
    P_W = T_world_camA (s P_A)                          (P_A: the cloud in camera A's frame)

:func:`metric_scale` is the first line, :func:`pair_transform` the second; :func:`align_to_world`
applies them (or one of the alternatives below) plus confidence filtering and a workspace crop.

Where the predicted poses are the weak part of a model (a small VGGT trained on little data places its
depth maps far better than its cameras), :func:`consistency_scale` fixes s without them: the known
poses place both views' depth maps, and s is the scale at which they agree with each other.
:func:`per_view_scales` frees each view's depth map to its own scale (solved jointly), so that views whose
predicted depths disagree in scale are not forced onto one number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import torch
import torch.nn.functional as F
from torch import Tensor

from argus.geometry import (camera_centers, invert_rigid, largest_baseline_pair, make_pose, pixel_rays, transform_points,
                            umeyama, unproject_depth)
from argus.reconstruction.base import ReconstructionOutput

__all__ = ["AlignedCloud", "metric_scale", "pair_transform", "umeyama_transform", "consistency_scale", "per_view_scales",
           "align_to_world", "AlignMode", "ALIGN_MODES"]

AlignMode = Literal["pair", "umeyama", "known_poses", "depth_consistency", "per_view_consistency"]
ALIGN_MODES: tuple[str, ...] = ("pair", "umeyama", "known_poses", "depth_consistency", "per_view_consistency")

#: Camera centres closer than this (metres, or model units for predictions) have no baseline.
MIN_BASELINE = 1e-6


@dataclass
class AlignedCloud:
    """A metric point cloud in the world (robot base) frame.

    Attributes:
        points: ``[B, N, 3]`` with ``N = V * h * w``.
        mask: ``[B, N]`` bool, True for points that survived validity, confidence and workspace filters.
        colors: ``[B, N, 3]``.
        features: ``[B, N, C]`` or None.
        scale: ``[B]`` the metric scale s applied to the model frame.
        T_world_model: ``[B, 4, 4]`` the similarity that maps model to world (scale in its 3x3 block).
        pair: ``[B, 2]`` the camera indices (A, B) that fixed the scale.
        view_scale: ``[B, V]`` the scale each view's depth got (``scale`` repeated, except with
            ``per_view_consistency``, whose ``scale`` is their mean).
    """

    points: Tensor
    mask: Tensor
    colors: Tensor
    features: Tensor | None
    scale: Tensor
    T_world_model: Tensor
    pair: Tensor
    grid: tuple[int, int, int] = (0, 0, 0)
    """``(V, h, w)``: the reconstruction grid the N points come from, in order (N = V * h * w)."""
    view_scale: Tensor | None = None


def metric_scale(T_world_cam: Tensor, T_model_cam: Tensor, valid: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Equation 1's scale: real over predicted baseline of the largest-baseline pair.

    Args:
        T_world_cam: ``[B, V, 4, 4]`` known poses.
        T_model_cam: ``[B, V, 4, 4]`` predicted poses in the model frame.
        valid: ``[B, V]`` bool, the views that are there (None: all); the pair is chosen among them. A row with
            fewer than 2 (a lost camera) has no baseline: it gets :data:`FALLBACK_SCALE` and the pair ``(a, a)``
            of its valid view (``(0, 0)`` with none), so that the layer stays finite (see :data:`FALLBACK_SCALE`).
    Returns:
        ``s [B]`` and the pair ``[B, 2]``.
    Raises:
        ValueError: fewer than 2 views, coincident camera centres, or a zero predicted baseline (of rows with
            at least 2 valid views).
    """
    if T_world_cam.shape[1] < 2:
        raise ValueError(f"extrinsics must hold at least 2 views to fix the metric scale; got V={T_world_cam.shape[1]}")
    pair, real = largest_baseline_pair(T_world_cam, valid)
    alone = _fewer_than_two(valid, real)
    real = torch.where(alone, torch.ones_like(real), real)
    if bool((real < MIN_BASELINE).any()):
        raise ValueError(
            f"extrinsics: all camera centres coincide (largest baseline {float(real.min()):.2e} m); "
            "the metric scale needs two cameras at different positions"
        )
    cp = camera_centers(T_model_cam)
    idx = pair[..., None].expand(-1, -1, 3)
    pa, pb = cp.gather(1, idx).unbind(1)
    pred = torch.where(alone, torch.full_like(real, 1.0 / FALLBACK_SCALE), (pa - pb).norm(dim=-1))
    if bool((pred < MIN_BASELINE * real).any()):
        raise ValueError(
            f"T_model_cam: the predicted baseline of cameras {pair[pred.argmin()].tolist()} is zero "
            f"({float(pred.min()):.2e}); the reconstruction's poses cannot fix the scale"
        )
    return real / pred, pair


FALLBACK_SCALE = 1.0
"""The scale of a row with fewer than 2 valid views (no baseline fixes it): unit. Exact for a reconstruction in
metres (sensor depth, the calibration-conditioned VGGT, whose scale is 1 by construction); a plain VGGT's single
view is then placed, by that view's known pose, at the model's own unit (finite, not metric)."""


def _fewer_than_two(valid: Tensor | None, real: Tensor) -> Tensor:
    """``[B]`` bool: rows with fewer than 2 valid views (never, without a mask)."""
    if valid is None:
        return torch.zeros_like(real, dtype=torch.bool)
    return valid.sum(-1) < 2


def _similarity(s: Tensor, R: Tensor, t: Tensor) -> Tensor:
    return make_pose(s[..., None, None] * R, t)


def pair_transform(T_world_cam: Tensor, T_model_cam: Tensor, valid: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
    """Equation 1 as a similarity ``T_world_model [B, 4, 4]``: ``T_world_camA * S(s) * T_camA_model``.

    Expanding ``P_W = R_wA s R_mA^T (P_m - t_mA) + t_wA``. Returns the transform, ``s`` and the pair.
    ``valid [B, V]``: the views that are there (:func:`metric_scale`); camera A is one of them.
    """
    s, pair = metric_scale(T_world_cam, T_model_cam, valid)
    return _pair_similarity(T_world_cam, T_model_cam, s, pair), s, pair


def _pair_similarity(T_world_cam: Tensor, T_model_cam: Tensor, s: Tensor, pair: Tensor) -> Tensor:
    """``T_world_camA * S(s) * T_camA_model`` for camera A = ``pair[:, 0]``."""
    a = pair[:, 0, None, None, None].expand(-1, 1, 4, 4)
    T_wA = T_world_cam.gather(1, a)[:, 0]
    T_mA = T_model_cam.gather(1, a)[:, 0]
    R = T_wA[:, :3, :3] @ T_mA[:, :3, :3].transpose(-1, -2)
    t = T_wA[:, :3, 3] - s[:, None] * (R @ T_mA[:, :3, 3, None])[..., 0]
    return _similarity(s, R, t)


def _disagreement(s: Tensor, rays: Tensor, d_src: Tensor, ok_src: Tensor, T_dst_src: Tensor, K_dst: Tensor, d_dst: Tensor,
                  ok_dst: Tensor, s_dst: Tensor | None = None, trunc: float | None = None) -> Tensor:
    """Median relative depth disagreement ``[B, G]`` for scales ``s [B, G]``: source pixels (``rays [B, n, 3]`` at
    z = 1, depth ``d_src [B, n]``) scaled, moved by the metric ``T_dst_src [B, 4, 4]`` and compared with the
    destination's depth ``d_dst [B, h, w]`` at the pixel they land on, scaled by ``s_dst [B, G]`` (default ``s``;
    NaN: too few land). With ``trunc``: instead the mean over all valid source pixels of ``min(r, trunc) / trunc``,
    a pixel that lands nowhere counting 1 (so a scale at which the views barely overlap cannot look good)."""
    s_dst = s if s_dst is None else s_dst
    B, G = s.shape
    h, w = d_dst.shape[-2:]
    P = rays * d_src[..., None]  # [B, n, 3] model units
    Y = s[..., None, None] * (P @ T_dst_src[:, :3, :3].transpose(-1, -2))[:, None] + T_dst_src[:, None, None, :3, 3]
    z = Y[..., 2]  # [B, G, n]
    uv = (Y @ K_dst[:, None].transpose(-1, -2))[..., :2] / z.clamp(min=1e-9)[..., None]
    inside = (z > 1e-6) & (uv >= 0).all(-1) & (uv[..., 0] < w) & (uv[..., 1] < h) & ok_src[:, None]
    # bilinear (pixel centres at +0.5 = align_corners=False); only where all four neighbours are valid
    grid = (uv / uv.new_tensor([w, h]) * 2 - 1).nan_to_num(0.0).clamp(-2, 2)
    both = torch.stack([d_dst * ok_dst, ok_dst.to(d_dst.dtype)], 1)  # [B, 2, h, w]
    samp = F.grid_sample(both, grid, mode="bilinear", padding_mode="zeros", align_corners=False)  # [B, 2, G, n]
    target = samp[:, 0]
    hit = inside & (samp[:, 1] > 1 - 1e-6)
    r = ((z - s_dst[..., None] * target).abs() / z.clamp(min=1e-9)).masked_fill(~hit, float("nan"))
    if trunc is not None:
        t = (r.nan_to_num(trunc).clamp(max=trunc) / trunc).masked_fill(~ok_src[:, None], 0.0)
        return t.sum(-1) / ok_src.to(t.dtype).sum(-1, keepdim=True).clamp(min=1)
    enough = hit.float().mean(-1) >= 0.02  # the views must overlap somewhere
    return torch.where(enough, r.nanmedian(-1).values, torch.full_like(s, float("nan")))


def consistency_scale(depth: Tensor, K: Tensor, T_world_cam: Tensor, valid: Tensor, pair: Tensor | None = None,
                      lo: float = 1e-2, hi: float = 1e2, steps: int = 48, refine: int = 2, stride: int = 2) -> Tensor:
    """The metric scale ``s [B]`` at which two views' depth maps agree once the *known* poses place them.

    For candidate scales, view B's pixels at depth ``s d_B`` are moved into camera A with the metric
    ``T_camA_camB`` and compared with ``s d_A`` where they land (and A into B); ``s`` minimises the median
    relative disagreement. Only the known baseline fixes it (a depth map alone has no scale), so it is
    equation 1 with the baseline measured through the depth maps instead of the predicted cameras.
    A grid in log s over ``[lo, hi]``, refined ``refine`` times around the best value.

    Args:
        depth: ``[B, V, h, w]`` model-scale z-depth; ``K [B, V, 3, 3]`` known intrinsics of that grid
            (pixel centres at +0.5); ``T_world_cam [B, V, 4, 4]`` known poses; ``valid [B, V, h, w]``.
        pair: ``[B, 2]`` the views to use (default: the largest real baseline).
        stride: use every ``stride``-th pixel of the source views.
    Raises:
        ValueError: when the views never overlap at any candidate scale.
    """
    B, V, h, w = depth.shape
    if pair is None:
        pair = largest_baseline_pair(T_world_cam)[0]
    bi = torch.arange(B, device=depth.device)
    dt = depth.dtype
    ok = valid & (depth > 0)
    a, b = pair[:, 0], pair[:, 1]
    T_ab = invert_rigid(T_world_cam[bi, a]) @ T_world_cam[bi, b]
    # per direction (source -> destination): the source's strided rays, depth and mask, the destination's maps
    view = lambda i: (pixel_rays(K[bi, i].to(dt), h, w)[:, ::stride, ::stride].reshape(B, -1, 3),  # noqa: E731
                      depth[bi, i, ::stride, ::stride].reshape(B, -1), ok[bi, i, ::stride, ::stride].reshape(B, -1))
    dst = lambda i: (K[bi, i].to(dt), depth[bi, i], ok[bi, i])  # noqa: E731
    b_into_a, a_into_b = (*view(b), T_ab, *dst(a)), (*view(a), invert_rigid(T_ab), *dst(b))

    def cost(s: Tensor) -> Tensor:
        return torch.stack([_disagreement(s, *b_into_a), _disagreement(s, *a_into_b)]).nanmean(0)

    log_s = torch.linspace(math.log(lo), math.log(hi), steps, device=depth.device, dtype=dt).expand(B, steps)
    step = (log_s[0, 1] - log_s[0, 0]).item()
    for it in range(refine + 1):
        c = cost(log_s.exp())
        if bool(torch.isnan(c).all(-1).any()):
            raise ValueError("depth / extrinsics: the two views never overlap at any scale in "
                             f"[{lo}, {hi}]; depth_consistency needs views that see common surfaces")
        best = log_s.gather(1, c.nan_to_num(float("inf")).argmin(-1, keepdim=True))  # [B, 1]
        if it < refine:
            log_s = best + torch.linspace(-step, step, steps, device=depth.device, dtype=dt)
            step = 2 * step / (steps - 1)
    return best[:, 0].exp()


def per_view_scales(depth: Tensor, K: Tensor, T_world_cam: Tensor, valid: Tensor, steps: int = 33,
                    span: float = 0.7, stride: int = 2, lo: float = 1e-2, hi: float = 1e2, starts: int = 4,
                    refine: int = 8, trunc: float = 0.1) -> Tensor:
    """One metric scale per view ``[B, V]``, solved jointly so that every pair of views agrees once the known
    poses place them (the per-view form of :func:`consistency_scale`).

    A depth map whose scale is off by a factor of its own (a learned model predicts each view's depth with
    its own error) cannot be fixed by one common s. The known baseline makes each view's scale observable:
    view v's pixels at ``s_v d_v``, moved into view u with the metric ``T_camu_camv``, must land at
    ``s_u d_u``. The search starts from a truncated mean of the relative disagreement over all ordered pairs
    of views, ``min(r, trunc)`` with a pixel that lands in no view counting ``trunc`` (the median of
    :func:`consistency_scale` has minima where the views barely overlap once their scales differ), and is
    refined on the median (the truncated mean trades residual for overlap near the answer); the refined
    start with the lowest truncated cost wins. The largest-baseline pair is solved on a joint log grid, common scale over ``[lo, hi]`` x
    the ratio of its two scales over ``+-span``; its ``starts`` best local minima are each refined ``refine`` times
    on a local 17 x 17 grid (its span halved each time) and the best kept; every other view's scale then
    follows against that pair, on a log grid over ``[lo, hi]`` refined the same way.

    Not for a scene that is one plane: a plane scaled about one camera centre and the same plane scaled
    about another are again planes, so two views of a plane agree along a whole family of scale pairs
    (only one combination of them is fixed). Relief (objects, a second surface) makes the per-view scales
    observable; the more of the image it fills, the better conditioned they are.

    Args:
        depth: ``[B, V, h, w]`` model-scale z-depth (V >= 2); ``K [B, V, 3, 3]`` known intrinsics of that grid;
            ``T_world_cam [B, V, 4, 4]`` known poses; ``valid [B, V, h, w]``.
        steps: candidates per grid axis; ``span``: the largest log ratio of the pair's two scales searched;
            ``stride``: use every stride-th source pixel; ``lo, hi``: the common scales searched.
    Cost: the first grid evaluates ``2 steps^2`` scale pairs on every strided pixel (about 2 k pairs x 1 k
    pixels for 64 px views); an analysis tool, not a training-time layer.
    Raises:
        ValueError: fewer than 2 views, or views that never overlap (from :func:`consistency_scale`).
    """
    B, V, h, w = depth.shape
    if V < 2:
        raise ValueError(f"depth must hold at least 2 views for per-view scales; got V={V}")
    if steps < 3 or span <= 0 or refine < 0 or starts < 1:
        raise ValueError(f"steps must be >= 3, span > 0, refine >= 0 and starts >= 1; got steps={steps}, span={span}, "
                         f"refine={refine}, starts={starts}")
    dt, dev = depth.dtype, depth.device
    ok = valid & (depth > 0)
    rays = pixel_rays(K.to(dt).flatten(0, 1), h, w).reshape(B, V, h, w, 3)[:, :, ::stride, ::stride].reshape(B, V, -1, 3)
    d_src = depth[..., ::stride, ::stride].reshape(B, V, -1)
    ok_src = ok[..., ::stride, ::stride].reshape(B, V, -1)
    T_inv = invert_rigid(T_world_cam)
    bi = torch.arange(B, device=dev)

    def directed(S: Tensor, v: Tensor, u: Tensor, t: float | None) -> Tensor:
        """View ``v [B]`` into view ``u [B]`` at candidate scales ``S [B, G, V]`` -> ``[B, G]``."""
        pick = lambda i: S.gather(2, i[:, None, None].expand(B, S.shape[1], 1))[..., 0]  # noqa: E731
        return _disagreement(pick(v), rays[bi, v], d_src[bi, v], ok_src[bi, v], T_inv[bi, u] @ T_world_cam[bi, v],
                             K[bi, u].to(dt), depth[bi, u], ok[bi, u], pick(u), t)

    def cost(S: Tensor, views: list[tuple[Tensor, Tensor]], t: float | None = None) -> Tensor:
        """Mean over the view pairs ``views`` (both directions) of the median disagreement ``[B, G]`` (inf: no
        overlap), or with ``t`` of the truncated one (1: no overlap)."""
        c = torch.stack([directed(S, x, y, t) for v, u in views for x, y in ((v, u), (u, v))])
        return c.nanmean(0).nan_to_num(float("inf"))

    # 1. the largest-baseline pair on a joint grid: common scale (log, over [lo, hi]) x ratio of the two (log, +-span);
    #    the best `starts` local minima refined separately (the median has spurious minima at small scales),
    #    the best refined one kept; 2. every other view against that pair: a log grid over [lo, hi], then refined
    a, b = largest_baseline_pair(T_world_cam)[0].unbind(-1)
    oa, ob = (F.one_hot(i, V).to(dt)[:, None] for i in (a, b))  # [B, 1, V]

    def scales(C: Tensor, R: Tensor) -> Tensor:  # log common scale, log ratio [B, G] -> [B, G, V]
        return (C - R / 2)[..., None].exp() * oa + (C + R / 2)[..., None].exp() * ob + (1 - oa - ob) * C[..., None].exp()

    log_c = torch.linspace(math.log(lo), math.log(hi), 2 * steps, device=dev, dtype=dt)
    log_r = torch.linspace(-span, span, steps, device=dev, dtype=dt)
    C, R = (x.reshape(1, -1).expand(B, -1) for x in torch.meshgrid(log_c, log_r, indexing="ij"))
    c = cost(scales(C, R), [(a, b)], trunc)
    if bool((c >= 1).all(-1).any()):
        raise ValueError(f"depth / extrinsics: the views never overlap at any scale in [{lo}, {hi}]; per-view scales "
                         "need views that see common surfaces")
    # the starts: the grid's local minima (3 x 3), best first; a wide shallow basin would otherwise take them all
    grid_c = c.reshape(B, 1, 2 * steps, steps)
    is_min = grid_c <= -F.max_pool2d(-grid_c, 3, stride=1, padding=1)
    c = torch.where(is_min & (grid_c < 1), grid_c, torch.full_like(grid_c, float("inf"))).reshape(B, -1)
    k = min(starts, c.shape[1])
    top = c.topk(k, dim=-1, largest=False).indices  # [B, k]
    cc, cr = C.gather(1, top), R.gather(1, top)  # [B, k] the starts
    dc, dr = (log_c[1] - log_c[0]).item(), (log_r[1] - log_r[0]).item()
    local = torch.linspace(-1.0, 1.0, 17, device=dev, dtype=dt)
    lc, lr = (x.reshape(-1) for x in torch.meshgrid(local, local, indexing="ij"))  # [289]
    for _ in range(refine):
        C = (cc[..., None] + dc * lc).reshape(B, -1)  # [B, k * 289]
        R = (cr[..., None] + dr * lr).reshape(B, -1)
        i = cost(scales(C, R), [(a, b)]).reshape(B, k, -1).argmin(-1, keepdim=True)  # [B, k, 1]
        cc, cr = C.reshape(B, k, -1).gather(2, i)[..., 0], R.reshape(B, k, -1).gather(2, i)[..., 0]
        dc, dr = dc / 2, dr / 2  # halved: a start a few spacings from the basin still walks into it
    j = cost(scales(cc, cr), [(a, b)], trunc).argmin(-1)  # [B] the refined start the truncated cost prefers
    s = scales(cc[bi, j][:, None], cr[bi, j][:, None])[:, 0]  # [B, V]
    eye = torch.eye(V, device=dev, dtype=dt)
    for v in range(V):  # the other views, one at a time (a handful), each against the pair
        free = (a != v) & (b != v)
        if not bool(free.any()):
            continue
        vv = torch.full_like(a, v)

        def moved(f: Tensor) -> Tensor:  # [B, G] factors for view v -> [B, G, V]
            return s[:, None, :] * (1 + (f[..., None] - 1) * eye[v])

        g = torch.logspace(math.log10(lo), math.log10(hi), 4 * steps, device=dev, dtype=dt)[None].expand(B, -1) / s[:, v:v + 1]
        f = g.gather(1, cost(moved(g), [(vv, a), (vv, b)], trunc).argmin(-1, keepdim=True))  # [B, 1]
        width = math.log(hi / lo) / (4 * steps)
        for _ in range(refine):
            g = f * (torch.linspace(-width, width, steps, device=dev, dtype=dt).exp()[None])
            f = g.gather(1, cost(moved(g), [(vv, a), (vv, b)]).argmin(-1, keepdim=True))
            width /= 2
        s = torch.where(free[:, None], moved(f)[:, 0], s)
    return s


def umeyama_transform(T_world_cam: Tensor, T_model_cam: Tensor) -> tuple[Tensor, Tensor]:
    """Sim(3) least-squares fit of all predicted to all known camera poses (V >= 3).

    Each camera contributes its centre and three points along its axes, ``c + L R e_k``, with L
    the mean spread of the centres in that frame (so the points correspond under any similarity):
    the orientations then fix the rotation even when the centres are collinear.
    Returns ``T_world_model [B, 4, 4]`` and ``s [B]``.
    """
    V = T_world_cam.shape[1]
    if V < 3:
        raise ValueError(f"align mode 'umeyama' needs at least 3 views; got V={V} (use mode='pair')")

    def anchors(T: Tensor) -> Tensor:
        c = camera_centers(T).double()  # [B, V, 3]
        L = (c - c.mean(1, keepdim=True)).norm(dim=-1).mean(1)  # [B]
        axes = c[:, :, None] + L[:, None, None, None] * T[..., :3, :3].double().transpose(-1, -2)  # [B, V, 3, 3]
        return torch.cat([c, axes.flatten(1, 2)], 1), L

    (src, L_src), (dst, L_dst) = anchors(T_model_cam), anchors(T_world_cam)
    if bool((L_src < MIN_BASELINE).any()) or bool((L_dst < MIN_BASELINE).any()):
        raise ValueError("T_model_cam / extrinsics: camera centres coincide; Umeyama needs cameras at different positions")
    s, R, t = umeyama(src, dst)
    dt = T_world_cam.dtype
    return _similarity(s, R, t).to(dt), s.to(dt)


def _filter_confidence(conf: Tensor, valid: Tensor, percentile: float | None, threshold: float | None) -> Tensor:
    """Keep points above an absolute threshold and above the given percentile of each sample's
    valid confidences. ``conf, valid [B, N]``."""
    keep = valid.clone()
    if threshold is not None:
        keep &= conf >= threshold
    if percentile is not None:
        if not 0.0 <= percentile < 100.0:
            raise ValueError(f"conf_percentile must be in [0, 100); got {percentile}")
        masked = torch.where(keep, conf, torch.full_like(conf, float("nan")))
        q = torch.nanquantile(masked.float(), percentile / 100.0, dim=-1, keepdim=True)
        keep &= conf >= torch.nan_to_num(q, nan=float("inf")).to(conf.dtype)
    return keep


def align_to_world(
    rec: ReconstructionOutput,
    extrinsics: Tensor,
    mode: AlignMode = "pair",
    conf_percentile: float | None = None,
    conf_threshold: float | None = None,
    workspace: Tensor | None = None,
    view_valid: Tensor | None = None,
) -> AlignedCloud:
    """Bring a reconstruction into the metric world frame.

    Modes:
        ``pair``: equation 1 (baseline-ratio scale, then camera A's known pose).
        ``umeyama``: Sim(3) fit of all predicted to all known camera centres (3+ views).
        ``known_poses``: place each view's predicted depth with the *known* intrinsics
            (``rec.intrinsics``) and extrinsics, scaled by equation 1's ratio; the predicted poses
            only fix the scale, so their rotation errors cannot shift one view against another.
        ``depth_consistency``: as ``known_poses``, the scale from :func:`consistency_scale` (the
            known baseline seen through the depth maps); the predicted poses are not used.
        ``per_view_consistency``: as ``depth_consistency`` with one scale per view
            (:func:`per_view_scales`); ``AlignedCloud.scale`` reports their mean.
    A reconstruction that is already metric in the world frame (``rec.metric_world``) is passed
    through whatever the mode.

    Args:
        rec: backend output, ``points [B, V, h, w, 3]`` etc.
        extrinsics: ``[B, V, 4, 4]`` known ``T_world_cam``.
        conf_percentile: drop each sample's points below this percentile of confidence.
        conf_threshold: drop points with confidence below this value.
        workspace: ``[2, 3]`` or ``[B, 2, 3]`` world box (min corner, max corner) to crop to.
        view_valid: ``[B, V]`` bool, the views that are there (None: all): a missing view (a lost camera)
            contributes no points, and the pair that fixes the scale is chosen among the others; a row with
            fewer than 2 gets :data:`FALLBACK_SCALE`. ``umeyama`` and ``per_view_consistency`` (analysis tools)
            take no missing views.
    """
    B, V, h, w, _ = rec.points.shape
    dev, dt = rec.points.device, rec.points.dtype
    if view_valid is not None:
        if not isinstance(view_valid, Tensor) or view_valid.dtype != torch.bool or view_valid.shape != (B, V):
            got = list(view_valid.shape) if isinstance(view_valid, Tensor) else type(view_valid).__name__
            raise ValueError(f"view_valid must be a bool tensor [B, V] = [{B}, {V}]; got {got}")
        if mode in ("umeyama", "per_view_consistency") and not rec.metric_world and not bool(view_valid.all()):
            raise ValueError(f"align mode {mode!r} takes no missing views (view_valid all true); got "
                             f"{int((~view_valid).sum())} missing; use mode='pair', 'known_poses' or 'depth_consistency'")
        rec = replace(rec, valid=rec.valid & view_valid[:, :, None, None].to(rec.valid.device))
    s_view: Tensor | None = None
    if rec.metric_world:
        T = torch.eye(4, device=dev, dtype=dt).expand(B, 4, 4)
        s = torch.ones(B, device=dev, dtype=dt)
        pair = torch.zeros(B, 2, dtype=torch.long, device=dev)
        pts = rec.points
    elif mode in ("known_poses", "depth_consistency", "per_view_consistency"):
        if rec.depth is None or rec.intrinsics is None:
            raise ValueError(f"align mode {mode!r} needs a reconstruction with depth and intrinsics; got None")
        if mode == "known_poses":
            T, s, pair = pair_transform(extrinsics, rec.T_model_cam, view_valid)  # T reported; only s is used
            s_view = s[:, None].expand(B, V)
        elif mode == "depth_consistency":  # the predicted poses only enter the reported T
            pair, real = largest_baseline_pair(extrinsics, view_valid)
            two = ~_fewer_than_two(view_valid, real)
            s = torch.full((B,), FALLBACK_SCALE, device=dev, dtype=dt)
            if bool(two.any()):
                s[two] = consistency_scale(rec.depth[two], rec.intrinsics[two], extrinsics[two], rec.valid[two], pair[two]).to(dt)
            s_view = s[:, None].expand(B, V)
            T = _pair_similarity(extrinsics, rec.T_model_cam, s, pair)
        else:
            pair = largest_baseline_pair(extrinsics)[0]
            s_view = per_view_scales(rec.depth, rec.intrinsics, extrinsics, rec.valid)
            s = s_view.mean(1)
            T = _pair_similarity(extrinsics, rec.T_model_cam, s, pair)
        cam = unproject_depth(rec.depth * s_view[:, :, None, None], rec.intrinsics)  # [B, V, h, w, 3]
        pts = transform_points(extrinsics, cam.reshape(B, V, h * w, 3))
    else:  # a similarity from model to world, applied to every view's points
        if mode == "pair":
            T, s, pair = pair_transform(extrinsics, rec.T_model_cam, view_valid)
        elif mode == "umeyama":
            T, s = umeyama_transform(extrinsics, rec.T_model_cam)
            pair = largest_baseline_pair(extrinsics)[0]
        else:
            raise ValueError(f"mode must be one of {list(ALIGN_MODES)}; got {mode!r}")
        pts = transform_points(T[:, None], rec.points.reshape(B, V, h * w, 3))

    pts = pts.reshape(B, V * h * w, 3)
    valid = rec.valid.reshape(B, -1) & torch.isfinite(pts).all(-1)
    mask = _filter_confidence(rec.confidence.reshape(B, -1), valid, conf_percentile, conf_threshold)
    if workspace is not None:
        box = torch.as_tensor(workspace, device=dev, dtype=dt)
        if box.shape not in ((2, 3), (B, 2, 3)):
            raise ValueError(f"workspace must be [2, 3] or [B, 2, 3] (min and max corners); got {list(box.shape)}")
        box = box.expand(B, 2, 3)
        mask &= ((pts >= box[:, None, 0]) & (pts <= box[:, None, 1])).all(-1)
    colors = rec.colors.reshape(B, V * h * w, 3)
    feats = rec.features.reshape(B, V * h * w, -1) if rec.features is not None else None
    view_scale = s_view if s_view is not None else s[:, None].expand(B, V)
    return AlignedCloud(points=pts, mask=mask, colors=colors, features=feats, scale=s, T_world_model=T, pair=pair,
                        grid=(V, h, w), view_scale=view_scale)
