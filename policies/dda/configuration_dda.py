"""Configuration of the 3D Diffuser Actor head (Ke et al. 2024): ``argus_dda``."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig

from policies.base import ArgusPolicyConfig


@PreTrainedConfig.register_subclass("argus_dda")
@dataclass
class DDAConfig(ArgusPolicyConfig):
    """3D Diffuser Actor hyper-parameters.

    A LeRobot ``PreTrainedConfig`` (``--policy.type=argus_dda``) that rebuilds the whole policy: besides the
    fields below it carries ``preprocess`` (the preprocessing's Hydra node: ``none`` or ``argus``),
    ``depth_unit`` and LeRobot's ``input_features`` / ``output_features``; see
    :class:`~policies.base.ArgusPolicyConfig`.

    Args:
        n_obs_steps: proprioception history length (the scene is the current frame).
        horizon, n_action_steps: predicted trajectory length and actions executed per chunk.
        embed_dim, num_heads, num_layers, scene_layers, ffn_mult: denoising transformer sizes
            (``embed_dim`` divisible by ``num_heads``, head dim divisible by 6 for 3D rotary).
        encoder_stages: ResNet-18 stages of the per-view image encoder (feature stride 4 for 1).
        num_scene_points: farthest-point-sampled scene tokens.
        depth_stride: pixel stride when lifting sensor depth to points (point source ``depth``).
        workspace: ``((x0, y0, z0), (x1, y1, z1))`` world box outside which scene points are dropped
            (None: keep all; ``configs/policy/dda.yaml`` takes the dataset's).
        position_dims, yaw_dim, gripper_dim: where position (xyz), yaw (or None: no rotation) and
            the gripper command sit in the action vector. Rotation is diffused as the 6D
            representation of R_z(yaw) (first two columns); the gripper is predicted with BCE.
        num_train_timesteps: DDPM steps; position uses ``scaled_linear`` and rotation
            ``squaredcos_cap_v2`` betas, as in the paper.
        inference_scheduler, num_inference_steps: DDPM (paper) or DDIM at inference.
        clip_sample: clip each denoising step's clean-sample estimate to the normalised range [-1, 1], as the
            paper's code does (diffusers' default there); without it a trajectory can leave the workspace.
        loss_weight_position, loss_weight_rotation, loss_weight_gripper: L1 noise losses (paper:
            30 / 10) and BCE.
    """

    n_obs_steps: int = 1
    horizon: int = 16
    n_action_steps: int = 8
    embed_dim: int = 120
    num_heads: int = 4
    num_layers: int = 4
    scene_layers: int = 1
    ffn_mult: int = 4
    encoder_stages: int = 1
    num_scene_points: int = 256
    depth_stride: int = 2
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    position_dims: tuple[int, int, int] = (0, 1, 2)
    yaw_dim: int | None = None
    gripper_dim: int | None = -1
    num_train_timesteps: int = 100
    position_beta_schedule: str = "scaled_linear"
    rotation_beta_schedule: str = "squaredcos_cap_v2"
    inference_scheduler: str = "DDPM"
    num_inference_steps: int = 100
    clip_sample: bool = True
    loss_weight_position: float = 30.0
    loss_weight_rotation: float = 10.0
    loss_weight_gripper: float = 1.0
    name: ClassVar[str] = "dda"
    #: preprocessings the head takes: sensor depth (none) or ARGUS's aligned cloud (argus)
    accepts_preprocess: ClassVar[tuple[str, ...] | None] = ("none", "argus")
    #: the rotation head gets no gradient on data without yaw, so DDP must look for unused parameters
    ddp_find_unused_parameters: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        self.position_dims = tuple(int(x) for x in self.position_dims)
        if self.workspace is not None:
            self.workspace = tuple(tuple(float(v) for v in row) for row in self.workspace)  # type: ignore[assignment]
        if len(self.position_dims) != 3:
            raise ValueError(f"position_dims must be 3 action indices (x, y, z); got {list(self.position_dims)}")
        if self.embed_dim % self.num_heads or (self.embed_dim // self.num_heads) % 6:
            raise ValueError(
                f"embed_dim / num_heads must be an integer divisible by 6 (3D rotary); got embed_dim={self.embed_dim}, num_heads={self.num_heads}"
            )
        if not 1 <= self.n_action_steps <= self.horizon:
            raise ValueError(f"n_action_steps must be in [1, horizon={self.horizon}]; got {self.n_action_steps}")
        if self.inference_scheduler not in ("DDPM", "DDIM"):
            raise ValueError(f"inference_scheduler must be 'DDPM' or 'DDIM'; got {self.inference_scheduler!r}")
        if not 1 <= self.encoder_stages <= 4:
            raise ValueError(f"encoder_stages must be in [1, 4]; got {self.encoder_stages}")

    #: the scene is lifted from depth when the preprocessing gives no aligned cloud
    uses_depth: ClassVar[bool] = True

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        # the trajectory starts at the current step
        return list(range(0, self.horizon))

    def to_dict(self) -> dict:
        return asdict(self)
