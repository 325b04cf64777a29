"""Configuration of the Diffusion Policy head (Chi et al. 2023) on ARGUS / baseline preprocessing: ``argus_dp``."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import ClassVar

from lerobot.configs import PreTrainedConfig

from policies.base import ArgusPolicyConfig


@PreTrainedConfig.register_subclass("argus_dp")
@dataclass
class DPConfig(ArgusPolicyConfig):
    """Diffusion Policy hyper-parameters (defaults follow the paper / LeRobot, minus pretrained weights).

    A LeRobot ``PreTrainedConfig`` (``--policy.type=argus_dp``) that rebuilds the whole policy: besides the
    fields below it carries ``preprocess`` (the preprocessing's Hydra node), ``depth_unit`` and LeRobot's
    ``input_features`` / ``output_features`` (state / action dims, camera image size); see
    :class:`~policies.base.ArgusPolicyConfig`.

    Args:
        n_obs_steps: observation frames the policy conditions on (current and previous).
        horizon: predicted action chunk length (must be a multiple of ``2 ** len(down_dims)``).
        n_action_steps: actions executed per chunk.
        crop_shape: ``(h, w)`` crop of each view (random in training, centre at inference), applied
            jointly to all channels of a view (image and KYC ray map alike); None = derived from
            ``crop_ratio`` and the view size.
        crop_ratio: crop side / view side when ``crop_shape`` is None; the default 0.9 crops every
            view, the ARGUS canonical view included (its camera frames the workspace with a margin for
            this shift); 1 = no crop; None = the preprocessing's ``default_crop_ratio`` (0.9 for all of
            them today).
        resize_shape: ``(h, w)`` resize before cropping (None = keep the view's size).
        vision_backbone: torchvision ResNet name; ``backbone_stages`` how many of its 4 residual
            stages to keep (4 = the paper's full ResNet-18; 1 is a tiny encoder for tests/CPU).
        crop_mode: how the training crop draws its window: ``"batch"`` (LeRobot's encoder: one window for the
            whole batch), ``"sample"`` (a window per sample, as Chi et al.'s Diffusion Policy and KYC) or
            ``"resized"`` (per sample, a square window of side ``crop_scale_min``-1 x the view, resized to the
            crop with nearest neighbours: KYC's "virtual cameras", the rays resampled with their pixels). The
            evaluation crop is the centre crop in every mode.
        stem_init: how a stem widened for extra channels (KYC's 6 ray channels) starts: ``"fresh"`` (a new
            convolution over all channels, as KYC's code does), ``"zero_extra"`` (the RGB slice as the
            3-channel stem, the extra channels' weights zero: the head starts as plain DP and learns to use them)
            or ``"mean_extra"`` (the RGB slice as the 3-channel stem, each extra channel's weights their mean over
            RGB: row dp_rgbd's depth channel, which then reaches the features from the first step). Both copy modes
            keep plain DP's RGB filters at the same seed.
        spatial_softmax_num_keypoints, down_dims, kernel_size, n_groups, diffusion_step_embed_dim,
        use_film_scale_modulation: LeRobot ``DiffusionConfig`` fields (ResNet-18 + GroupNorm encoder,
            conditional 1D UNet with FiLM).
        num_train_timesteps, beta_schedule, prediction_type, clip_sample: DDPM training schedule.
        inference_scheduler: ``"DDIM"`` or ``"DDPM"`` at inference; ``num_inference_steps`` its steps.
        action_mode: ``"absolute"`` or ``"relative"`` (actions minus the current state on
            ``relative_action_dims``); None = the preprocessing's ``default_action_mode`` (relative
            for KYC, absolute otherwise), resolved when the head is built. ``select_action`` always
            returns absolute actions in the world frame.
        relative_action_dims: action dims made relative; ``relative_state_dims`` the state dims
            they are relative to (default: the same indices; end-effector xyz first).
        use_state: condition on ``observation.state``.
        augment_degrees, augment_scale, augment_perspective: training-only random warps of each view, a
            camera-free stand-in for small viewpoint changes (a camera that moves round a table sees the
            table plane through a homography; region (a)'s cameras differ from the fixed ones by about
            +-5 degrees of image rotation, +-9% of scale and 1 px of residual perspective at 64 px): a random
            rotation up to ``augment_degrees``, a zoom drawn from ``augment_scale`` ``(lo, hi)`` (kornia
            ``RandomAffine``), then a perspective warp of distortion ``augment_perspective`` (kornia
            ``RandomPerspective``); 0 / None = off. Per view and sample, shared over the observation
            steps, before the random crop (which supplies the shift).
        augment_erase: probability, per view and sample, of erasing a random rectangle (2-12% of the view,
            kornia ``RandomErasing``) to 0, the renderer's background: a stand-in for the parts of a canonical
            view that another camera pair does not cover (0 = off; after the warps).
    """

    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    crop_shape: tuple[int, int] | None = None
    crop_ratio: float | None = 0.9
    resize_shape: tuple[int, int] | None = None
    vision_backbone: str = "resnet18"
    backbone_stages: int = 4
    stem_init: str = "fresh"
    crop_mode: str = "batch"
    crop_scale_min: float = 0.8
    spatial_softmax_num_keypoints: int = 32
    down_dims: tuple[int, ...] = (256, 512, 1024)
    kernel_size: int = 5
    n_groups: int = 8
    diffusion_step_embed_dim: int = 128
    use_film_scale_modulation: bool = True
    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 0.0001
    beta_end: float = 0.02
    prediction_type: str = "epsilon"
    clip_sample: bool = True
    clip_sample_range: float = 1.0
    inference_scheduler: str = "DDIM"
    num_inference_steps: int = 10
    do_mask_loss_for_padding: bool = False
    action_mode: str | None = None
    relative_action_dims: tuple[int, ...] = (0, 1, 2)
    relative_state_dims: tuple[int, ...] | None = None
    use_state: bool = True
    augment_degrees: float = 0.0
    augment_scale: tuple[float, float] | None = None
    augment_perspective: float = 0.0
    augment_erase: float = 0.0
    name: ClassVar[str] = "dp"
    #: any preprocessing: views of whatever shape it declares
    accepts_preprocess: ClassVar[tuple[str, ...] | None] = None
    ddp_find_unused_parameters: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        for k in ("crop_shape", "resize_shape", "relative_state_dims"):
            v = getattr(self, k)
            if v is not None:
                setattr(self, k, tuple(int(x) for x in v))
        if self.augment_scale is not None:
            self.augment_scale = tuple(float(x) for x in self.augment_scale)
        self.down_dims = tuple(int(x) for x in self.down_dims)
        self.relative_action_dims = tuple(int(x) for x in self.relative_action_dims)
        if self.crop_ratio is not None and not 0.0 < self.crop_ratio <= 1.0:
            raise ValueError(f"crop_ratio must be in (0, 1]; got {self.crop_ratio}")
        if not 0.0 <= self.augment_erase <= 1.0:
            raise ValueError(f"augment_erase must be a probability in [0, 1]; got {self.augment_erase}")
        if not 0.0 <= self.augment_perspective < 1.0:
            raise ValueError(f"augment_perspective must be in [0, 1); got {self.augment_perspective}")
        if not 0.0 <= self.augment_degrees <= 180.0:
            raise ValueError(f"augment_degrees must be in [0, 180]; got {self.augment_degrees}")
        if self.augment_scale is not None and not (len(self.augment_scale) == 2 and 0 < self.augment_scale[0] <= self.augment_scale[1]):
            raise ValueError(f"augment_scale must be (lo, hi) with 0 < lo <= hi, or None; got {self.augment_scale}")
        if self.crop_mode not in ("batch", "sample", "resized"):
            raise ValueError(f"crop_mode must be 'batch', 'sample' or 'resized'; got {self.crop_mode!r}")
        if not 0.0 < self.crop_scale_min <= 1.0:
            raise ValueError(f"crop_scale_min must be in (0, 1]; got {self.crop_scale_min}")
        if self.stem_init not in ("fresh", "zero_extra", "mean_extra"):
            raise ValueError(f"stem_init must be 'fresh', 'zero_extra' or 'mean_extra'; got {self.stem_init!r}")
        if not 1 <= self.backbone_stages <= 4:
            raise ValueError(f"backbone_stages must be in [1, 4]; got {self.backbone_stages}")
        if self.n_obs_steps < 1:
            raise ValueError(f"n_obs_steps must be >= 1; got {self.n_obs_steps}")
        if not 1 <= self.n_action_steps <= self.horizon - self.n_obs_steps + 1:
            raise ValueError(
                f"n_action_steps must be in [1, horizon - n_obs_steps + 1] = [1, {self.horizon - self.n_obs_steps + 1}]; "
                f"got {self.n_action_steps}"
            )
        f = 2 ** len(self.down_dims)
        if self.horizon % f:
            raise ValueError(f"horizon must be a multiple of 2**len(down_dims) = {f}; got horizon={self.horizon}")
        if self.action_mode not in (None, "absolute", "relative"):
            raise ValueError(f"action_mode must be 'absolute' or 'relative'; got {self.action_mode!r}")
        if self.inference_scheduler not in ("DDIM", "DDPM"):
            raise ValueError(f"inference_scheduler must be 'DDIM' or 'DDPM'; got {self.inference_scheduler!r}")
        if self.relative_state_dims is not None and len(self.relative_state_dims) != len(self.relative_action_dims):
            raise ValueError(
                f"relative_state_dims must have as many entries as relative_action_dims ({len(self.relative_action_dims)}); "
                f"got {self.relative_state_dims}"
            )

    def resolved(self, preprocess) -> DPConfig:
        """This config with the fields left to the preprocessing (``None``) filled from it."""
        return replace(
            self,
            action_mode=self.action_mode or preprocess.default_action_mode,
            crop_ratio=preprocess.default_crop_ratio if self.crop_ratio is None else self.crop_ratio,
        )

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))

    def to_dict(self) -> dict:
        return asdict(self)
