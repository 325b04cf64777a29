"""3D Diffuser Actor (Ke et al. 2024), compact re-implementation in torch.

Scene: points (sensor depth lifted with the calibration, the paper's "classical" input, or
ARGUS's aligned cloud with ``preprocess=argus``) are farthest-point subsampled; each point's
token is the mean of a small image encoder's features bilinearly sampled where the point
projects in every view that sees it. A denoising transformer over the action trajectory
(position + 6D rotation) attends to itself and to the scene tokens with 3D *relative* rotary
attention (rotary embeddings of metric xyz on queries and keys make the logits depend on
position differences only); the diffusion timestep and proprioception condition every layer by
AdaLN. Position and rotation are noised with the paper's DDPM schedules (``scaled_linear`` and
``squaredcos_cap_v2``); the gripper is predicted with BCE.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence

import torch
import torch.nn.functional as F
import torchvision
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from diffusers.schedulers.scheduling_ddpm import DDPMScheduler
from lerobot.policies.diffusion.modeling_diffusion import DiffusionSinusoidalPosEmb
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from argus.geometry import grid_subsample
from argus.schema import camera_streams, depth_key
from policies.base import ArgusPolicyMixin
from policies.common import (ACTION, STATE, MinMaxNormalizer, check_policy_batch, gather_views, obs_to_batch, require_keys,
                             row_noise)
from policies.dda.configuration_dda import DDAConfig
from policies.pointcloud import crop_to_box, farthest_point_sample, lift_depth
from policies.preprocess import ArgusPreprocess, Preprocess


# ------------------------------------------------------------------------------------ geometry
def pool_features(points: Tensor, fmaps: Tensor, K: Tensor, T_world_cam: Tensor, image_size: tuple[int, int]) -> Tensor:
    """Mean over views of features ``fmaps [B, V, C, h, w]`` sampled where ``points [B, M, 3]`` project.

    ``K`` is for the full ``image_size`` images; views where a point is behind the camera or outside
    the image do not count. Returns ``[B, M, C]`` (zeros for points no view sees).
    """
    from argus.geometry import invert_rigid, project_points, transform_points

    B, V, C, h, w = fmaps.shape
    H, W = image_size
    pc = transform_points(invert_rigid(T_world_cam), points[:, None])  # [B, V, M, 3]
    uv, z = project_points(pc, K)  # [B, V, M, 2], [B, V, M]
    grid = torch.stack([uv[..., 0] / W * 2 - 1, uv[..., 1] / H * 2 - 1], -1)  # [B, V, M, 2]
    inside = (z > 1e-4) & (grid.abs() <= 1).all(-1)
    f = F.grid_sample(fmaps.flatten(0, 1), grid.flatten(0, 1)[:, None], mode="bilinear", align_corners=False)  # [BV, C, 1, M]
    f = f[:, :, 0].transpose(1, 2).unflatten(0, (B, V))  # [B, V, M, C]
    wgt = inside.to(f.dtype)[..., None]
    return (f * wgt).sum(1) / wgt.sum(1).clamp(min=1.0)


# ------------------------------------------------------------------------------------ attention
class Rotary3D(nn.Module):
    """Rotary embedding of metric 3D positions: head_dim/3 channels per axis, wavelengths 1 cm - 4 m."""

    def __init__(self, head_dim: int, min_wavelength: float = 0.01, max_wavelength: float = 4.0) -> None:
        super().__init__()
        per_axis = head_dim // 3
        wl = torch.logspace(math.log10(min_wavelength), math.log10(max_wavelength), per_axis // 2)
        self.register_buffer("freq", 2 * math.pi / wl, persistent=False)

    def forward(self, pos: Tensor) -> tuple[Tensor, Tensor]:
        """``pos [B, N, 3]`` metres -> ``cos, sin [B, 1, N, head_dim]``."""
        ang = pos[..., None] * self.freq  # [B, N, 3, per_axis/2]
        ang = ang.flatten(-2).repeat_interleave(2, dim=-1)  # pairs share an angle
        return ang.cos()[:, None], ang.sin()[:, None]


def apply_rotary(x: Tensor, cos: Tensor, sin: Tensor) -> Tensor:
    x1, x2 = x[..., 0::2], x[..., 1::2]
    rot = torch.stack([-x2, x1], dim=-1).flatten(-2)
    return x * cos + rot * sin


class RotaryAttention(nn.Module):
    """Multi-head attention with 3D rotary positions on queries and keys (relative in xyz)."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.q, self.k, self.v, self.o = (nn.Linear(dim, dim) for _ in range(4))
        self.rope = Rotary3D(dim // heads)

    def forward(self, x: Tensor, xpos: Tensor, ctx: Tensor, cpos: Tensor, cmask: Tensor | None = None) -> Tensor:
        B, N, D = x.shape
        split = lambda t: t.unflatten(-1, (self.heads, -1)).transpose(1, 2)  # noqa: E731
        q, k, v = split(self.q(x)), split(self.k(ctx)), split(self.v(ctx))
        cq, sq = self.rope(xpos)
        ck, sk = self.rope(cpos)
        q, k = apply_rotary(q, cq, sq), apply_rotary(k, ck, sk)
        mask = None if cmask is None else cmask[:, None, None, :]
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        return self.o(out.transpose(1, 2).reshape(B, N, D))


def _mlp(dim: int, mult: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(dim, dim * mult), nn.GELU(), nn.Linear(dim * mult, dim))


class SceneLayer(nn.Module):
    """Pre-LN self-attention over scene tokens (rotary 3D) + FFN."""

    def __init__(self, dim: int, heads: int, mult: int) -> None:
        super().__init__()
        self.n1, self.n2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.attn, self.ffn = RotaryAttention(dim, heads), _mlp(dim, mult)

    def forward(self, x: Tensor, pos: Tensor, mask: Tensor) -> Tensor:
        h = self.n1(x)
        x = x + self.attn(h, pos, h, pos, mask)
        return x + self.ffn(self.n2(x))


class DenoiseLayer(nn.Module):
    """Trajectory self-attention, cross-attention to the scene, FFN; each AdaLN-modulated by ``cond``."""

    def __init__(self, dim: int, heads: int, mult: int) -> None:
        super().__init__()
        self.norms = nn.ModuleList(nn.LayerNorm(dim, elementwise_affine=False) for _ in range(3))
        self.self_attn, self.cross_attn, self.ffn = RotaryAttention(dim, heads), RotaryAttention(dim, heads), _mlp(dim, mult)
        self.ada = nn.Sequential(nn.SiLU(), nn.Linear(dim, 9 * dim))
        nn.init.zeros_(self.ada[1].weight)
        nn.init.zeros_(self.ada[1].bias)

    def forward(self, x: Tensor, xpos: Tensor, ctx: Tensor, cpos: Tensor, cmask: Tensor, cond: Tensor) -> Tensor:
        mods = self.ada(cond)[:, None].chunk(9, dim=-1)
        for i, fn in enumerate((
            lambda h: self.self_attn(h, xpos, h, xpos),
            lambda h: self.cross_attn(h, xpos, ctx, cpos, cmask),
            self.ffn,
        )):
            shift, scale, gate = mods[3 * i], mods[3 * i + 1], mods[3 * i + 2]
            x = x + (1 + gate) * fn(self.norms[i](x) * (1 + scale) + shift)
        return x


# ---------------------------------------------------------------------------------------- head
def yaw_to_6d(yaw: Tensor) -> Tensor:
    """``[...]`` yaw -> first two columns of R_z(yaw), ``[..., 6]``."""
    c, s, z = yaw.cos(), yaw.sin(), torch.zeros_like(yaw)
    return torch.stack([c, s, z, -s, c, z], dim=-1)


def sixd_to_yaw(r: Tensor) -> Tensor:
    """``[..., 6]`` -> yaw of the (Gram-Schmidt) rotation's first column projected on the xy plane."""
    a = F.normalize(r[..., :3], dim=-1)
    return torch.atan2(a[..., 1], a[..., 0])


def reads_depth(preprocess: Preprocess) -> bool:
    """Whether the head reads sensor depth: its scene comes from depth unless ARGUS's reconstruction does without
    it (the one rule, for the features it declares, the batches it gathers and the observations it requires)."""
    return not isinstance(preprocess, ArgusPreprocess) or bool(preprocess.use_depth)


class DiffuserActorHead(ArgusPolicyMixin, PreTrainedPolicy):
    """3D Diffuser Actor as a LeRobot ``PreTrainedPolicy`` (``argus_dda``; ``DDAPolicy`` is LeRobot's name for it).

    Args:
        config: :class:`DDAConfig`.
        preprocess: :class:`~policies.preprocess.NonePreprocess` (scene from sensor depth, the
            paper's classical input) or :class:`~policies.preprocess.ArgusPreprocess` (ARGUS's
            aligned cloud; the canonical render is not used); None: built from ``config.preprocess``.
        state_dim, action_dim, image_size, stats, dataset_stats, dataset_meta: as for the DP head
            (:class:`~policies.dp.DiffusionPolicyHead`).
    """

    config_class = DDAConfig
    name = "argus_dda"

    def __init__(self, config: DDAConfig, preprocess: Preprocess | None = None, state_dim: int | None = None,
                 action_dim: int | None = None, image_size: tuple[int, int] | None = None,
                 stats: Mapping[str, Mapping[str, object]] | None = None, *, dataset_stats=None, dataset_meta=None) -> None:
        super().__init__(config)
        preprocess, state_dim, action_dim, image_size = self._setup(config, preprocess, state_dim, action_dim, image_size,
                                                                    depth=reads_depth)
        if stats is None:
            stats = self._lerobot_stats(config, dataset_stats, dataset_meta)
        if preprocess.name not in config.accepts_preprocess:
            raise ValueError(f"policy=dda needs preprocess=none (sensor depth) or preprocess=argus (aligned cloud); got preprocess={preprocess.name}")
        self.config, self.preprocess = config, preprocess
        self.state_dim, self.action_dim, self.image_size = int(state_dim), int(action_dim), tuple(image_size)
        self.from_argus = isinstance(preprocess, ArgusPreprocess)
        c = config
        grip = None if c.gripper_dim is None else c.gripper_dim % action_dim
        covered = set(c.position_dims) | ({c.yaw_dim} if c.yaw_dim is not None else set()) | ({grip} if grip is not None else set())
        if covered != set(range(action_dim)) or max(c.position_dims) >= state_dim:
            raise ValueError(
                f"policy position_dims {list(c.position_dims)}, yaw_dim {c.yaw_dim} and gripper_dim {c.gripper_dim} must cover "
                f"the {action_dim} action dims exactly (and position_dims must index observation.state, dim {state_dim})"
            )
        self.grip_dim = grip
        self.rot_dim = 6 if c.yaw_dim is not None else 0
        D = c.embed_dim
        res = torchvision.models.resnet18(weights=None)
        stem = [res.conv1, nn.GroupNorm(4, 64), res.relu, res.maxpool]
        stages = [res.layer1, res.layer2, res.layer3, res.layer4][: c.encoder_stages]
        out_ch = [64, 128, 256, 512][c.encoder_stages - 1]
        self.encoder = nn.Sequential(*stem, *stages, nn.Conv2d(out_ch, D, 1))
        for m in list(self.encoder.modules()):  # GroupNorm instead of BatchNorm (as DP)
            for name, child in list(m.named_children()):
                if isinstance(child, nn.BatchNorm2d):
                    setattr(m, name, nn.GroupNorm(max(1, child.num_features // 16), child.num_features))
        self.scene_layers = nn.ModuleList(SceneLayer(D, c.num_heads, c.ffn_mult) for _ in range(c.scene_layers))
        self.proprio_token = nn.Linear(state_dim, D)
        self.time_emb = nn.Sequential(DiffusionSinusoidalPosEmb(D), nn.Linear(D, D), nn.Mish(), nn.Linear(D, D))
        self.cond_proprio = nn.Linear(state_dim * c.n_obs_steps, D)
        self.traj_in = nn.Linear(3 + self.rot_dim, D)
        self.traj_pos = nn.Parameter(torch.zeros(1, c.horizon, D))
        nn.init.normal_(self.traj_pos, std=0.02)
        self.layers = nn.ModuleList(DenoiseLayer(D, c.num_heads, c.ffn_mult) for _ in range(c.num_layers))
        self.out_norm = nn.LayerNorm(D)
        self.out_pos, self.out_rot, self.out_grip = nn.Linear(D, 3), nn.Linear(D, max(self.rot_dim, 1)), nn.Linear(D, 1)
        kw = dict(num_train_timesteps=c.num_train_timesteps, prediction_type="epsilon", clip_sample=False)
        self.pos_sched = DDPMScheduler(beta_schedule=c.position_beta_schedule, **kw)
        self.rot_sched = DDPMScheduler(beta_schedule=c.rotation_beta_schedule, **kw)
        self.set_sampler(c.inference_scheduler, c.num_inference_steps)
        stats = stats or {}
        st, ac = stats.get(STATE, {}), stats.get(ACTION, {})
        self.state_norm = MinMaxNormalizer(st.get("min", [0.0] * state_dim), st.get("max", [1.0] * state_dim), STATE)
        pd = list(c.position_dims)
        amin = torch.as_tensor(ac.get("min", [0.0] * action_dim), dtype=torch.float32)[pd]
        amax = torch.as_tensor(ac.get("max", [1.0] * action_dim), dtype=torch.float32)[pd]
        self.pos_norm = MinMaxNormalizer(amin, amax, "action position")
        ws = torch.tensor(c.workspace, dtype=torch.float32) if c.workspace is not None else None
        self.register_buffer("workspace", ws, persistent=False)
        self.reset()

    def set_sampler(self, scheduler: str, steps: int) -> None:
        """Sample with ``scheduler`` (``DDPM``: the training schedule, or ``DDIM``) in ``steps`` denoising steps
        (a trained head can be scored with another sampler; the config records the one in use)."""
        c = self.config
        if scheduler not in ("DDPM", "DDIM"):
            raise ValueError(f"scheduler must be 'DDPM' or 'DDIM'; got {scheduler!r}")
        if not 1 <= int(steps) <= c.num_train_timesteps:
            raise ValueError(f"steps must be in [1, num_train_timesteps={c.num_train_timesteps}]; got {steps}")
        kw = dict(num_train_timesteps=c.num_train_timesteps, prediction_type="epsilon", clip_sample=bool(c.clip_sample))
        cls = DDIMScheduler if scheduler == "DDIM" else DDPMScheduler
        self.pos_infer = cls(beta_schedule=c.position_beta_schedule, **kw)
        self.rot_infer = cls(beta_schedule=c.rotation_beta_schedule, **kw)
        c.inference_scheduler, c.num_inference_steps = scheduler, int(steps)

    # --------------------------------------------------------------------------- scene tokens
    def encode_scene(self, batch: Mapping[str, Tensor]) -> tuple[Tensor, Tensor, Tensor]:
        """Current-frame scene tokens ``[B, M, D]``, positions ``[B, M, 3]`` and mask ``[B, M]``."""
        cams = self.preprocess.cameras
        v = gather_views(batch, cams, calibration=True, depth=reads_depth(self.preprocess), where="policy=dda")
        img, K, T = v["images"][:, -1], v["K"][:, -1], v["T_world_cam"][:, -1]
        depth = v["depth"][:, -1] if v["depth"] is not None else None
        if self.from_argus:
            cloud = self.preprocess.aligned_cloud(img, K, T, depth)
            pts, valid = cloud.points, cloud.mask
            st = self.config.depth_stride
            if st > 1:  # same budget and the same pixel grid as the depth path
                grid = (pts.shape[0], *cloud.grid)
                pts = grid_subsample(pts.view(*grid, 3), st, channels_last=True).flatten(1, 3)
                valid = grid_subsample(valid.view(grid), st).flatten(1, 3)
        else:
            pts, valid = lift_depth(depth, K, T, self.config.depth_stride)
        if self.workspace is not None:
            valid = crop_to_box(pts, valid, self.workspace)
        idx = farthest_point_sample(pts, valid, self.config.num_scene_points)
        pos = pts.gather(1, idx[..., None].expand(-1, -1, 3))
        mask = valid.gather(1, idx)
        B, V = img.shape[:2]
        fmaps = self.encoder(img.flatten(0, 1) * 2 - 1).unflatten(0, (B, V))
        tok = pool_features(pos, fmaps, K, T, tuple(img.shape[-2:]))
        pos = torch.where(mask[..., None], pos, torch.zeros_like(pos))
        for layer in self.scene_layers:
            tok = layer(tok, pos, mask)
        return tok, pos, mask

    def _context(self, batch: Mapping[str, Tensor]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        tok, pos, mask = self.encode_scene(batch)
        state = batch[STATE]  # [B, n_obs, S]
        s_norm = self.state_norm.normalize(state)
        ee = state[:, -1, list(self.config.position_dims)]
        ptok = self.proprio_token(s_norm[:, -1])[:, None]
        ctx = torch.cat([tok, ptok], 1)
        cpos = torch.cat([pos, ee[:, None]], 1)
        cmask = torch.cat([mask, torch.ones_like(mask[:, :1])], 1)
        return ctx, cpos, cmask, self.cond_proprio(s_norm.flatten(1))

    def denoise(self, pos_t: Tensor, rot_t: Tensor | None, t: Tensor, ctx: Tensor, cpos: Tensor, cmask: Tensor,
                pcond: Tensor) -> tuple[Tensor, Tensor | None, Tensor]:
        """Noisy normalised positions ``[B, H, 3]`` (+ rotations ``[B, H, 6]``) at step ``t [B]`` ->
        predicted noise for each and gripper logits ``[B, H]``."""
        x_in = pos_t if rot_t is None else torch.cat([pos_t, rot_t], -1)
        x = self.traj_in(x_in) + self.traj_pos
        xpos = self.pos_norm.unnormalize(pos_t).clamp(-10, 10)  # metric positions of the noisy trajectory
        cond = self.time_emb(t) + pcond
        for layer in self.layers:
            x = layer(x, xpos, ctx, cpos, cmask, cond)
        x = self.out_norm(x)
        return self.out_pos(x), (self.out_rot(x) if rot_t is not None else None), self.out_grip(x)[..., 0]

    # ------------------------------------------------------------------------------- training
    def _check(self, batch: Mapping[str, Tensor], need_action: bool) -> None:
        c = self.config
        check_policy_batch(batch, c.n_obs_steps, c.horizon, self.state_dim, self.action_dim, need_action, "DiffuserActorHead")

    def forward(self, batch: Mapping[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Diffusion loss (L1 on position / rotation noise, BCE on the gripper) on a training batch."""
        self._check(batch, need_action=True)
        c = self.config
        act = batch[ACTION]
        B = act.shape[0]
        pos0 = self.pos_norm.normalize(act[..., list(c.position_dims)])
        t = torch.randint(0, c.num_train_timesteps, (B,), device=act.device)
        eps_p = torch.randn_like(pos0)
        pos_t = self.pos_sched.add_noise(pos0, eps_p, t)
        rot_t = eps_r = None
        if self.rot_dim:
            rot0 = yaw_to_6d(act[..., c.yaw_dim])
            eps_r = torch.randn_like(rot0)
            rot_t = self.rot_sched.add_noise(rot0, eps_r, t)
        ctx, cpos, cmask, pcond = self._context(batch)
        pred_p, pred_r, grip = self.denoise(pos_t, rot_t, t, ctx, cpos, cmask, pcond)
        keep = (~batch["action_is_pad"]).float() if "action_is_pad" in batch else torch.ones(act.shape[:2], device=act.device)
        denom = keep.sum().clamp(min=1.0)
        lp = ((pred_p - eps_p).abs().mean(-1) * keep).sum() / denom
        loss = c.loss_weight_position * lp
        info = {"loss_position": float(lp.detach())}
        if self.rot_dim:
            lr = ((pred_r - eps_r).abs().mean(-1) * keep).sum() / denom
            loss = loss + c.loss_weight_rotation * lr
            info["loss_rotation"] = float(lr.detach())
        if self.grip_dim is not None:
            target = (act[..., self.grip_dim] > 0.5).float()
            lg = (F.binary_cross_entropy_with_logits(grip, target, reduction="none") * keep).sum() / denom
            loss = loss + c.loss_weight_gripper * lg
            info["loss_gripper"] = float(lg.detach())
        info["loss"] = float(loss.detach())
        return loss, info

    # ------------------------------------------------------------------------------ inference
    @property
    def noise_shape(self) -> tuple[int, int]:
        """Shape of one row of the ``noise`` that :meth:`predict_action_chunk` takes: ``(horizon, 3 + 6)``
        (position, then 6-D rotation when the action has a yaw)."""
        return (self.config.horizon, 3 + self.rot_dim)

    @torch.no_grad()
    def predict_action_chunk(self, batch: Mapping[str, Tensor], noise: Tensor | None = None,
                             generator: Sequence[torch.Generator] | None = None) -> Tensor:
        """Observations ``[B, n_obs_steps, ...]`` -> ``[B, n_action_steps, A]`` world-frame actions.

        ``noise``: ``[B, *noise_shape]`` initial sample; ``generator``: one CPU generator per row for the
        DDPM steps' own noise, so that a row's chunk does not depend on its batch-mates.
        """
        self._check(batch, need_action=False)
        c = self.config
        ctx, cpos, cmask, pcond = self._context(batch)
        B = ctx.shape[0]
        dev = ctx.device
        pos = torch.randn(B, c.horizon, 3, device=dev) if noise is None else noise[..., :3]
        rot = (torch.randn(B, c.horizon, 6, device=dev) if noise is None else noise[..., 3:9]) if self.rot_dim else None
        self.pos_infer.set_timesteps(c.num_inference_steps)
        self.rot_infer.set_timesteps(c.num_inference_steps)
        grip = None
        for t in self.pos_infer.timesteps:
            tt = torch.full((B,), int(t), device=dev, dtype=torch.long)
            ep, er, grip = self.denoise(pos, rot, tt, ctx, cpos, cmask, pcond)
            pos = self.pos_infer.step(ep, t, pos, generator=generator).prev_sample
            if rot is not None:
                rot = self.rot_infer.step(er, t, rot, generator=generator).prev_sample
        out = torch.zeros(B, c.horizon, self.action_dim, device=dev)
        out[..., list(c.position_dims)] = self.pos_norm.unnormalize(pos)
        if rot is not None:
            out[..., c.yaw_dim] = sixd_to_yaw(rot)
        if self.grip_dim is not None:
            out[..., self.grip_dim] = (grip.sigmoid() > 0.5).float()
        return out[:, : c.n_action_steps]

    def reset(self, seeds: Sequence[int] | None = None) -> None:
        """Clear the observation and action queues (call at every episode start).

        ``seeds``: one per batch row; each row's initial noise and DDPM step noise then come from its
        own generator, so an episode's actions do not depend on which episodes share its batch.
        """
        self._obs_queue: deque = deque(maxlen=self.config.n_obs_steps)
        self._action_queue: deque = deque(maxlen=self.config.n_action_steps)
        self._row_generators = None if seeds is None else [torch.Generator().manual_seed(int(s)) for s in seeds]

    @torch.no_grad()
    def select_action(self, obs: Mapping[str, object], noise: Tensor | None = None) -> Tensor:
        """One environment observation -> action ``[B, A]`` (world frame)."""
        dev = next(self.parameters()).device
        b = obs_to_batch(obs, dev)
        need = [STATE] + [k for c in self.preprocess.cameras for k in camera_streams(c, depth=False)]
        if reads_depth(self.preprocess):
            need += [depth_key(c) for c in self.preprocess.cameras]
        require_keys(b, need, "select_action(obs)")
        self._obs_queue.append(b)
        while len(self._obs_queue) < self.config.n_obs_steps:
            self._obs_queue.appendleft(self._obs_queue[0])
        if not self._action_queue:
            last = self._obs_queue[-1]
            batch = {k: v[:, None] for k, v in last.items()}
            batch[STATE] = torch.stack([q[STATE] for q in self._obs_queue], 1)
            gens = self._row_generators
            if noise is None and gens is not None:
                noise = row_noise(gens, self.noise_shape, batch[STATE])
            self._action_queue.extend(self.predict_action_chunk(batch, noise, generator=gens).transpose(0, 1))
        return self._action_queue.popleft()


DDAPolicy = DiffuserActorHead
"""LeRobot's name for the head (``get_policy_class("argus_dda")`` imports ``<Name>Policy`` from this module)."""
