"""Diffusion Policy head on top of LeRobot 0.6's Diffusion Policy modules.

The observation encoder (ResNet-18, GroupNorm, spatial softmax, no pretrained weights), the
conditional 1D UNet with FiLM and the DDPM training loss are LeRobot's ``DiffusionModel``; this
module adds what ARGUS needs around it: a :class:`~policies.preprocess.Preprocess` in front
(canonical view / raw views / KYC ray maps / RGB-D), encoders with wider first convolutions for
extra channels (KYC: 9, RGB-D: 4), DP3's point encoder for a point-cloud preprocessing
(``preprocess=cloud``: its 64-d feature takes LeRobot's env-state slot of the UNet's conditioning),
a DDIM sampler with a configurable number of steps at inference, min-max normalisation stored in
the state dict, relative actions, and LeRobot's policy interface (``forward(batch) -> (loss, info)``,
``predict_action_chunk``, ``select_action``, ``reset``). The head is a LeRobot ``PreTrainedPolicy``
(``argus_dp``; ``DPPolicy`` is LeRobot's name for it): ``DiffusionPolicyHead(config)`` /
``from_pretrained(dir)`` rebuild it from its config alone.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence

import torch
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from diffusers.schedulers.scheduling_ddpm import DDPMScheduler
from einops import rearrange
from kornia.augmentation import AugmentationSequential, RandomAffine, RandomErasing, RandomPerspective
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionModel, SpatialSoftmax
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.utils import get_output_shape
from lerobot.utils.constants import OBS_ENV_STATE
from torch import Tensor, nn

from policies.base import ArgusPolicyMixin
from policies.common import ACTION, STATE, MinMaxNormalizer, check_policy_batch, obs_to_batch, require_keys, row_noise
from policies.dp.configuration_dp import DPConfig
from policies.dp.point_encoder import DP3Encoder
from policies.preprocess import Preprocess

OBS_IMAGES = "observation.images"


def _widen_first_conv(backbone: nn.Sequential, in_channels: int, init: str = "fresh") -> None:
    """Replace the ResNet stem convolution with one taking ``in_channels``: ``init="fresh"`` a new convolution,
    ``"zero_extra"`` the old one's weights on its channels and zeros on the extra ones (same outputs at init),
    ``"mean_extra"`` the old weights on its channels and their mean over them on each extra one (a depth channel
    starts as a grey-level one: it reaches the features, and gets input gradients, from the first step). The old
    convolution was drawn before, so the two copy modes keep the RGB filters of plain DP at the same seed (and
    mean_extra every other parameter too: it draws nothing)."""
    conv = backbone[0]
    if not isinstance(conv, nn.Conv2d):
        raise ValueError(f"expected a ResNet backbone whose first child is Conv2d; got {type(conv).__name__}")
    if conv.in_channels == in_channels:
        return
    args = (in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding)
    # mean_extra sets every weight itself and draws nothing from the RNG, so the modules built after it (the next
    # encoder's pool) are plain DP's too; fresh / zero_extra keep their draw (their committed runs' initialisation)
    new = (nn.utils.skip_init(nn.Conv2d, *args, bias=conv.bias is not None) if init == "mean_extra"
           else nn.Conv2d(*args, bias=conv.bias is not None))
    if init in ("zero_extra", "mean_extra"):
        if in_channels < conv.in_channels:
            raise ValueError(f"stem_init={init!r} widens the stem; got {in_channels} < {conv.in_channels} channels")
        with torch.no_grad():
            extra = conv.weight.mean(1, keepdim=True) if init == "mean_extra" else torch.zeros_like(conv.weight[:, :1])
            new.weight.copy_(extra.expand_as(new.weight))
            new.weight[:, :conv.in_channels] = conv.weight
            if conv.bias is not None:
                new.bias.copy_(conv.bias)
    backbone[0] = new


def _sample_crop(crop_shape: tuple[int, int], mode: str, scale_min: float) -> nn.Module:
    """A training crop with its own window per sample (``"sample"``), or also its own size resized to
    ``crop_shape`` with nearest neighbours (``"resized"``); kornia's, no parameters (the state dict is unchanged)."""
    import kornia.augmentation as KA

    if mode == "sample":
        return KA.RandomCrop(crop_shape, same_on_batch=False)
    return KA.RandomResizedCrop(crop_shape, scale=(scale_min ** 2, 1.0), ratio=(1.0, 1.0), resample="nearest")


class _DPModel(DiffusionModel):
    """LeRobot's ``DiffusionModel`` with a separate inference scheduler (DDIM by default)."""

    def __init__(self, config: DiffusionConfig, in_channels: int, inference_scheduler: str, num_inference_steps: int,
                 backbone_stages: int = 4, stem_init: str = "fresh", crop_mode: str = "batch", crop_scale_min: float = 0.8,
                 point_encoder: nn.Module | None = None):
        super().__init__(config)
        # a point-cloud observation (DP3): its encoder's feature enters the UNet's conditioning as LeRobot's env state
        self.point_encoder = point_encoder
        encoders = [] if not config.image_features else (
            self.rgb_encoder if isinstance(self.rgb_encoder, nn.ModuleList) else [self.rgb_encoder])
        for enc in encoders:
            if backbone_stages < 4:
                # Keep the stem and the first `backbone_stages` residual stages (small models, tests).
                enc.backbone = enc.backbone[: 4 + backbone_stages]
                h, w = config.crop_shape or config.resize_shape or next(iter(config.image_features.values())).shape[1:]
                fmap = get_output_shape(enc.backbone, (1, 3, h, w))[1:]
                enc.pool = SpatialSoftmax(fmap, num_kp=config.spatial_softmax_num_keypoints)
            _widen_first_conv(enc.backbone, in_channels, stem_init)
            if enc.do_crop and config.crop_is_random and crop_mode != "batch":
                enc.maybe_random_crop = _sample_crop(tuple(config.crop_shape), crop_mode, crop_scale_min)
        sched_cfg = dict(self.noise_scheduler.config)
        if inference_scheduler == "DDIM":
            keep = {"num_train_timesteps", "beta_start", "beta_end", "beta_schedule", "clip_sample", "clip_sample_range", "prediction_type"}
            self.inference_scheduler = DDIMScheduler(**{k: v for k, v in sched_cfg.items() if k in keep})
        else:
            self.inference_scheduler = DDPMScheduler.from_config(sched_cfg)
        self.num_inference_steps = int(num_inference_steps)

    def conditional_sample(self, batch_size: int, global_cond: Tensor | None = None,
                           generator: torch.Generator | Sequence[torch.Generator] | None = None,
                           noise: Tensor | None = None) -> Tensor:
        """Reverse diffusion with the inference scheduler: ``[B, horizon, A]`` normalised actions."""
        p = next(self.parameters())
        sample = noise if noise is not None else torch.randn(
            (batch_size, self.config.horizon, self.config.action_feature.shape[0]), dtype=p.dtype, device=p.device, generator=generator)
        self.inference_scheduler.set_timesteps(self.num_inference_steps)
        for t in self.inference_scheduler.timesteps:
            out = self.unet(sample, torch.full(sample.shape[:1], t, dtype=torch.long, device=sample.device), global_cond=global_cond)
            sample = self.inference_scheduler.step(out, t, sample, generator=generator).prev_sample
        return sample


class DiffusionPolicyHead(ArgusPolicyMixin, PreTrainedPolicy):
    """Diffusion Policy over the views a preprocessor produces.

    ``DiffusionPolicyHead(config)`` builds everything from the config (``config.preprocess`` and its
    features); train.py's :func:`~runner.build.make_policy` passes the parts it already has.

    Args:
        config: :class:`DPConfig`.
        preprocess: turns raw ``[B, T, ...]`` camera streams into ``views [B, T, N, C, h, w]``
            (None: built from ``config.preprocess``).
        state_dim, action_dim: sizes of ``observation.state`` and ``action``; image_size: ``(H, W)`` of
            the raw camera images (sizes the encoders for raw views). All three given: written into
            ``config``'s features; all None: read from them.
        stats: ``{"observation.state": {"min", "max"}, "action": {"min", "max"}}`` (action stats of
            *relative* actions when ``config.action_mode == "relative"``); None = from LeRobot's
            ``dataset_stats`` when given, else placeholders, to be filled by ``load_state_dict``.
        dataset_stats, dataset_meta: what ``lerobot-train`` passes (stats of the dataset, its metadata).
    """

    config_class = DPConfig
    name = "argus_dp"

    def __init__(self, config: DPConfig, preprocess: Preprocess | None = None, state_dim: int | None = None,
                 action_dim: int | None = None, image_size: tuple[int, int] | None = None,
                 stats: Mapping[str, Mapping[str, object]] | None = None, *, dataset_stats=None, dataset_meta=None) -> None:
        super().__init__(config)
        preprocess, state_dim, action_dim, image_size = self._setup(config, preprocess, state_dim, action_dim, image_size)
        config = config.resolved(preprocess)  # action mode / crop left open: the preprocessing's defaults
        if stats is None:
            stats = self._lerobot_stats(config, dataset_stats, dataset_meta)
        self.config = config
        self.preprocess = preprocess
        self.state_dim, self.action_dim = int(state_dim), int(action_dim)
        # A cloud (DP3) is encoded by DP3's point encoder into LeRobot's env-state slot; views by LeRobot's ResNet.
        self.point_input = getattr(preprocess, "output", "views") == "points"
        if self.point_input:
            # crop_ratio (0.9 by default) is the views' crop and has nothing to act on; explicit image options are errors
            image_opts = {"policy.crop_shape": config.crop_shape, "policy.resize_shape": config.resize_shape,
                          "policy.augment_*": config.augment_degrees or config.augment_scale or config.augment_perspective
                          or config.augment_erase or None}
            set_opts = {k: v for k, v in image_opts.items() if v is not None}
            if set_opts:
                raise ValueError(f"preprocess={preprocess.name} gives points, which {sorted(set_opts)} (image crops / warps) "
                                 f"do not apply to; leave them unset; got {set_opts}")
            self.view_names, c, crop, ratio = [], 0, None, 1.0
            obs_features = {OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (DP3Encoder().out_dim,))}
        else:
            specs = preprocess.view_specs(tuple(image_size))
            shapes = {tuple(s) for s in specs.values()}
            if len(shapes) != 1:
                raise ValueError(f"all views of preprocess={preprocess.name} must share one shape; got {specs}")
            c, h, w = next(iter(shapes))
            self.view_names = list(specs)
            crop = config.crop_shape
            ratio = config.crop_ratio
            if crop is None and ratio < 1.0:
                base = config.resize_shape or (h, w)
                crop = (int(base[0] * ratio), int(base[1] * ratio))
            if crop is not None and config.resize_shape is None and (crop[0] > h or crop[1] > w):
                raise ValueError(f"policy.crop_shape must fit in the views of preprocess={preprocess.name} ({h}x{w}); got {list(crop)}")
            obs_features = {f"{OBS_IMAGES}.{n}": PolicyFeature(FeatureType.VISUAL, (3, h, w)) for n in self.view_names}
        rel_state = config.relative_state_dims or config.relative_action_dims
        if config.action_mode == "relative" and (max(config.relative_action_dims) >= action_dim or max(rel_state) >= state_dim):
            raise ValueError(
                f"relative_action_dims {list(config.relative_action_dims)} / relative_state_dims {list(rel_state)} "
                f"must index action (dim {action_dim}) and observation.state (dim {state_dim})"
            )
        self.register_buffer("_rel_a", torch.tensor(config.relative_action_dims, dtype=torch.long), persistent=False)
        self.register_buffer("_rel_s", torch.tensor(rel_state, dtype=torch.long), persistent=False)
        lr_cfg = DiffusionConfig(
            input_features={STATE: PolicyFeature(FeatureType.STATE, (self.state_dim,)), **obs_features},
            output_features={ACTION: PolicyFeature(FeatureType.ACTION, (self.action_dim,))},
            device="cpu", n_obs_steps=config.n_obs_steps, horizon=config.horizon, n_action_steps=config.n_action_steps,
            vision_backbone=config.vision_backbone, resize_shape=config.resize_shape, crop_shape=crop,
            crop_ratio=ratio if config.resize_shape is not None else 1.0,
            crop_is_random=True, pretrained_backbone_weights=None, use_group_norm=True,
            spatial_softmax_num_keypoints=config.spatial_softmax_num_keypoints,
            use_separate_rgb_encoder_per_camera=preprocess.separate_encoders and len(self.view_names) > 1,
            down_dims=config.down_dims, kernel_size=config.kernel_size, n_groups=config.n_groups,
            diffusion_step_embed_dim=config.diffusion_step_embed_dim, use_film_scale_modulation=config.use_film_scale_modulation,
            noise_scheduler_type="DDPM", num_train_timesteps=config.num_train_timesteps, beta_schedule=config.beta_schedule,
            beta_start=config.beta_start, beta_end=config.beta_end, prediction_type=config.prediction_type,
            clip_sample=config.clip_sample, clip_sample_range=config.clip_sample_range,
            do_mask_loss_for_padding=config.do_mask_loss_for_padding,
        )
        points = DP3Encoder(box=getattr(preprocess, "workspace", None)) if self.point_input else None
        self.model = _DPModel(lr_cfg, c, config.inference_scheduler, config.num_inference_steps, config.backbone_stages,
                              config.stem_init, config.crop_mode, config.crop_scale_min, points)
        # training-only viewpoint warps and coverage erasing (no parameters: nothing enters the state dict)
        warps = ([RandomAffine(config.augment_degrees, scale=config.augment_scale, p=1.0)]
                 if config.augment_degrees > 0 or config.augment_scale is not None else [])
        warps += [RandomPerspective(config.augment_perspective, p=1.0)] if config.augment_perspective > 0 else []
        warps += [RandomErasing(scale=(0.02, 0.12), ratio=(0.3, 3.3), value=0.0, p=config.augment_erase)] if config.augment_erase > 0 else []
        self._warp = AugmentationSequential(*warps) if warps else None
        stats = stats or {}
        st, ac = stats.get(STATE, {}), stats.get(ACTION, {})
        self.state_norm = MinMaxNormalizer(st.get("min", [0.0] * self.state_dim), st.get("max", [1.0] * self.state_dim), STATE)
        self.action_norm = MinMaxNormalizer(ac.get("min", [0.0] * self.action_dim), ac.get("max", [1.0] * self.action_dim), ACTION)
        self.reset()

    # ----------------------------------------------------------------------------- helpers
    def _current_ref(self, state: Tensor) -> Tensor:
        """``state [B, S]`` -> reference ``[B, A]`` that relative actions are added to (0 off the relative dims)."""
        ref = state.new_zeros(state.shape[0], self.action_dim)
        ref[:, self._rel_a] = state[:, self._rel_s]
        return ref

    @property
    def _obs_key(self) -> str:
        """Where the observation enters LeRobot's model: views (``observation.images``) or a cloud's feature (env state)."""
        return OBS_ENV_STATE if self.point_input else OBS_IMAGES

    def _observe(self, batch: Mapping[str, Tensor]) -> Tensor:
        """``[B, T, ...]`` streams -> views ``[B, T, N, C, h, w]``, or DP3 scene features ``[B, T, 64]`` for a cloud
        (deterministic per frame, so a queued frame's feature is the one a stacked batch would give)."""
        out = self.preprocess(batch)
        if self.point_input:
            return self.model.point_encoder(out["points"], out["mask"])
        return out["views"]

    def _encode_inputs(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        return {STATE: self.state_norm.normalize(batch[STATE]), self._obs_key: self._observe(batch)}

    def _viewpoint_warp(self, views: Tensor) -> Tensor:
        """``views [B, T, N, C, h, w]`` -> the same, each (sample, view) warped by its own random
        rotation / zoom / homography, shared over the T observation steps (one camera per episode)."""
        B, T = views.shape[:2]
        flat = rearrange(views, "b t n c h w -> (b n) (t c) h w")
        return rearrange(self._warp(flat), "(b n) (t c) h w -> b t n c h w", b=B, t=T)

    def _check_batch(self, batch: Mapping[str, Tensor], need_action: bool) -> None:
        c = self.config
        check_policy_batch(batch, c.n_obs_steps, c.horizon, self.state_dim, self.action_dim, need_action, "DiffusionPolicyHead")

    # ----------------------------------------------------------------------------- training
    def forward(self, batch: Mapping[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Diffusion loss on a ``[B, T, ...]`` training batch (LeRobot keys + ``camera.*``)."""
        self._check_batch(batch, need_action=True)
        action = batch[ACTION]
        if self.config.action_mode == "relative":
            action = action - self._current_ref(batch[STATE][:, -1])[:, None]
        inputs = self._encode_inputs(batch)
        if self.training and self._warp is not None and not self.point_input:
            inputs[OBS_IMAGES] = self._viewpoint_warp(inputs[OBS_IMAGES])
        inputs[ACTION] = self.action_norm.normalize(action)
        inputs["action_is_pad"] = batch.get("action_is_pad", torch.zeros(action.shape[:2], dtype=torch.bool, device=action.device))
        loss = self.model.compute_loss(inputs)
        return loss, {"loss": float(loss.detach())}

    # ----------------------------------------------------------------------------- inference
    @property
    def noise_shape(self) -> tuple[int, int]:
        """Shape of one row of the ``noise`` that :meth:`predict_action_chunk` takes: ``(horizon, A)``."""
        return (self.config.horizon, self.action_dim)

    @torch.no_grad()
    def predict_action_chunk(self, batch: Mapping[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """``[B, n_obs_steps, ...]`` observations -> ``[B, n_action_steps, A]`` absolute world-frame actions."""
        self._check_batch(batch, need_action=False)
        inputs = self._encode_inputs(batch)
        return self._sample(inputs, batch[STATE][:, -1], noise)

    def _sample(self, inputs: dict[str, Tensor], state_now: Tensor, noise: Tensor | None,
                generator: Sequence[torch.Generator] | None = None) -> Tensor:
        global_cond = self.model._prepare_global_conditioning(inputs)
        B = inputs[STATE].shape[0]
        # per-row generators also drive a stochastic sampler's step noise (DDPM), not only the initial sample
        act = self.model.conditional_sample(B, global_cond=global_cond, noise=noise, generator=generator)
        start = self.config.n_obs_steps - 1
        act = self.action_norm.unnormalize(act[:, start:start + self.config.n_action_steps])
        if self.config.action_mode == "relative":
            act = act + self._current_ref(state_now)[:, None]
        return act

    def reset(self, seeds: Sequence[int] | None = None) -> None:
        """Clear the observation and action queues (call at every episode start).

        ``seeds``: one per batch row; each row's sampling noise then comes from its own generator,
        so an episode's actions do not depend on which episodes share its batch (DDIM is
        deterministic given that noise).
        """
        self._obs_queue: deque = deque(maxlen=self.config.n_obs_steps)
        self._action_queue: deque = deque(maxlen=self.config.n_action_steps)
        self._row_generators = None if seeds is None else [torch.Generator().manual_seed(int(s)) for s in seeds]

    @torch.no_grad()
    def select_action(self, obs: Mapping[str, object], noise: Tensor | None = None) -> Tensor:
        """One environment observation (``[B, ...]`` or unbatched) -> action ``[B, A]`` (world frame).

        Views are computed once per observation and queued; a new chunk is sampled when the
        action queue runs empty (the first call repeats the observation to fill the history).
        """
        dev = next(self.parameters()).device
        b = obs_to_batch(obs, dev)
        require_keys(b, [STATE] + self.preprocess.required_features(), "select_action(obs)")
        step = {k: v[:, None] for k, v in b.items()}  # T = 1
        self._obs_queue.append((self._observe(step)[:, 0], b[STATE]))
        while len(self._obs_queue) < self.config.n_obs_steps:
            self._obs_queue.appendleft(self._obs_queue[0])
        if not self._action_queue:
            v = torch.stack([q[0] for q in self._obs_queue], 1)
            s = torch.stack([q[1] for q in self._obs_queue], 1)
            inputs = {STATE: self.state_norm.normalize(s), self._obs_key: v}
            if noise is None and self._row_generators is not None:
                noise = row_noise(self._row_generators, self.noise_shape, s)
            chunk = self._sample(inputs, s[:, -1], noise, self._row_generators)
            self._action_queue.extend(chunk.transpose(0, 1))
        return self._action_queue.popleft()


DPPolicy = DiffusionPolicyHead
"""LeRobot's name for the head (``get_policy_class("argus_dp")`` imports ``<Name>Policy`` from this module)."""
