"""What the LeRobot-native heads (``argus_dp``, ``argus_dda``) share: config base, preprocessing from the config,
features <-> dims, statistics, saving / loading, and their configs as Hydra nodes (:mod:`runner.schemas`).

A head's config is a LeRobot ``PreTrainedConfig`` that rebuilds the whole policy on its own: its
``preprocess`` field holds the preprocessing as a Hydra node (``_target_`` + arguments, e.g.
``policies.preprocess.ArgusPreprocess`` with ``layer: {_target_: argus.ARGUS, ...}``) and its
``input_features`` / ``output_features`` give ``observation.state`` ``(S,)``, the cameras'
``observation.images.<cam>`` ``(3, H, W)`` and ``action`` ``(A,)``. So ``Head(config)``,
``Head.from_pretrained(dir)``, ``lerobot-train --policy.type=argus_dp`` and ``train.py`` build the same
module. Normalisation (min-max of state and action) lives inside the heads, not in LeRobot's processors.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import draccus
import torch
from huggingface_hub import save_torch_state_dict
from hydra.utils import instantiate
from lerobot.configs import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.optim.optimizers import AdamWConfig
from lerobot.optim.schedulers import DiffuserSchedulerConfig
from lerobot.policies.factory import get_policy_class
from safetensors.torch import load_file
from torch import Tensor, nn

from argus.schema import ACTION, STATE, check_depth_unit, depth_key, image_key
from policies.preprocess import Preprocess
from policies.presets import compose_preset
from policies.stats import compute_stats
from policies.weights import load_weights, policy_state_dict

__all__ = ["ArgusPolicyConfig", "ArgusPolicyMixin", "OPTIM_PRESET", "build_preprocess", "config_dict", "config_from_dict",
           "hydra_node", "policy_class", "preprocess_node"]

OPTIM_PRESET: dict[str, Any] = {"lr": 1.0e-4, "betas": (0.95, 0.999), "eps": 1.0e-8, "weight_decay": 1.0e-6,
                                 "grad_clip_norm": 10.0, "scheduler": "cosine", "warmup_steps": 500}
"""LeRobot's optimizer and scheduler presets for the heads: ``configs/train.yaml``'s ``optim`` defaults (a test keeps them
equal), written here so that a head installed outside a checkout needs no app config."""

#: PreTrainedConfig's own fields (device, hub, features, ...): LeRobot sets them, Hydra's ``policy`` node leaves
#: them out; ``n_obs_steps`` is a head hyper-parameter and stays in
_LEROBOT_FIELDS = frozenset(f.name for f in dataclasses.fields(PreTrainedConfig)) - {"n_obs_steps"}
#: fields train.py fills itself (from the ``preprocess`` group) or that only LeRobot's pipelines read
_RUNTIME_FIELDS = frozenset({"preprocess", "depth_unit"})


def preprocess_node(spec: Mapping[str, Any] | str | None) -> dict[str, Any]:
    """The preprocessing's Hydra node from a config's ``preprocess`` field.

    ``spec``: a node (``{"_target_": ..., ...}``), or a preset ``"<name> [hydra overrides ...]"``
    (:func:`policies.presets.compose_preset`, e.g. ``"argus"``, ``"none"``, ``"argus dataset.canonical.image_size=[32,32]"``),
    or None (= :data:`~policies.presets.DEFAULT_PRESET`).
    """
    if isinstance(spec, Mapping):
        if "_target_" not in spec:
            raise ValueError(f"policy.preprocess must be a Hydra node with _target_ (or a preset name such as 'argus'); "
                             f"got keys {sorted(spec)}")
        return dict(spec)
    return compose_preset(spec)


def build_preprocess(node: Mapping[str, Any]) -> nn.Module:
    """``hydra.utils.instantiate`` of a preprocessing node, checked to give a :class:`~policies.preprocess.Preprocess`."""
    pre = instantiate(dict(node))
    if not isinstance(pre, Preprocess):
        raise ValueError(f"policy.preprocess must build a policies.preprocess.Preprocess; got {type(pre).__name__}")
    return pre


@dataclass
class ArgusPolicyConfig(PreTrainedConfig):
    """LeRobot side of the heads' configs (subclasses add the hyper-parameters).

    Args:
        preprocess: the preprocessing, see :func:`preprocess_node` (train.py stores the composed
            ``preprocess`` group here; None = the ARGUS canonical view with the benchmark's defaults).
        depth_unit: the unit ``observation.depth.<cam>`` arrives in through LeRobot's pipelines ("mm":
            LeRobot datasets' default, and ``--env.type=argus_bench``'s); the heads work in metres.
    """

    preprocess: dict[str, Any] | str | None = None
    depth_unit: str = "mm"
    push_to_hub: bool = False  # LeRobot's default is True (and then wants a repo_id); this project keeps models local

    def __post_init__(self) -> None:
        if not self.device:  # PreTrainedConfig would warn on every train.py run: choose here, quietly
            self.device = "cuda" if torch.cuda.is_available() else "cpu"
        super().__post_init__()
        check_depth_unit(self.depth_unit, "policy.depth_unit")

    # ------------------------------------------------------------------ LeRobot's interface
    @property
    def normalization_mapping(self) -> dict[str, NormalizationMode]:
        """IDENTITY for every feature type: the heads normalise state and actions themselves."""
        return {t: NormalizationMode.IDENTITY for t in ("VISUAL", "STATE", "ENV", "ACTION")}

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self):
        """AdamW as train.py optimises (:data:`OPTIM_PRESET`)."""
        o = OPTIM_PRESET
        return AdamWConfig(lr=o["lr"], betas=o["betas"], eps=o["eps"], weight_decay=o["weight_decay"],
                           grad_clip_norm=o["grad_clip_norm"])

    def get_scheduler_preset(self):
        """diffusers' schedule named in ``configs/train.yaml`` (cosine with warmup)."""
        o = OPTIM_PRESET
        return DiffuserSchedulerConfig(name=o["scheduler"], num_warmup_steps=o["warmup_steps"])

    def validate_features(self) -> None:
        """ValueError unless ``input_features`` has the state and ``output_features`` the action."""
        if STATE not in (self.input_features or {}):
            raise ValueError(f"policy input_features must include {STATE}; got {sorted(self.input_features or {})}")
        if ACTION not in (self.output_features or {}):
            raise ValueError(f"policy output_features must include {ACTION}; got {sorted(self.output_features or {})}")

    # --------------------------------------------------------------- features <-> dims
    def dims(self, cameras: list[str]) -> tuple[int, int, tuple[int, int]]:
        """``(state_dim, action_dim, (H, W))`` from the features (images of ``cameras``, ``(3, H, W)``)."""
        self.validate_features()
        missing = [image_key(c) for c in cameras if image_key(c) not in self.input_features]
        if missing:
            raise ValueError(f"policy input_features lack the cameras the preprocessing reads: {missing}; "
                             f"got {sorted(self.input_features)}")
        sizes = {tuple(self.input_features[image_key(c)].shape[-2:]) for c in cameras}
        if len(sizes) != 1:
            raise ValueError(f"all cameras of the preprocessing must share one image size; got {sorted(sizes)}")
        return (int(self.input_features[STATE].shape[0]), int(self.output_features[ACTION].shape[0]),
                tuple(int(s) for s in sizes.pop()))  # type: ignore[return-value]

    def set_dims(self, cameras: list[str], state_dim: int, action_dim: int, image_size: tuple[int, int], depth: bool) -> None:
        """Write the features a head of these dims reads (``depth``: also ``observation.depth.<cam>``)."""
        H, W = (int(s) for s in image_size)
        feats = {STATE: PolicyFeature(FeatureType.STATE, (int(state_dim),))}
        feats.update({image_key(c): PolicyFeature(FeatureType.VISUAL, (3, H, W)) for c in cameras})
        if depth:
            feats.update({depth_key(c): PolicyFeature(FeatureType.VISUAL, (1, H, W)) for c in cameras})
        self.input_features = feats
        self.output_features = {ACTION: PolicyFeature(FeatureType.ACTION, (int(action_dim),))}

    # --------------------------------------------------------------------- Hydra
    @classmethod
    def hydra_node(cls) -> dict[str, Any]:
        """The Hydra ``policy`` node of this config: ``_target_`` and every hyper-parameter at its default."""
        return hydra_node(cls)



def _plain(v: Any) -> Any:
    return [_plain(x) for x in v] if isinstance(v, (tuple, list)) else v


def hydra_node(config_cls: type) -> dict[str, Any]:
    """``{_target_, _convert_: all, <field>: <default>}`` over a head config's own dataclass fields (the Hydra node
    :mod:`runner.schemas` stores)."""
    node: dict[str, Any] = {"_target_": f"{config_cls.__module__.rsplit('.', 1)[0]}.{config_cls.__name__}", "_convert_": "all"}
    for f in dataclasses.fields(config_cls):
        if f.name in _LEROBOT_FIELDS or f.name in _RUNTIME_FIELDS:
            continue
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default  # type: ignore[misc]
        node[f.name] = _plain(default)
    return node


class ArgusPolicyMixin:
    """Plumbing of the heads as LeRobot ``PreTrainedPolicy`` s: put before ``PreTrainedPolicy`` in the bases."""

    config: ArgusPolicyConfig

    @staticmethod
    def _setup(config: ArgusPolicyConfig, preprocess: nn.Module | None, state_dim: int | None, action_dim: int | None,
               image_size: tuple[int, int] | None, depth: Callable[[nn.Module], bool] | None = None,
               ) -> tuple[nn.Module, int, int, tuple[int, int]]:
        """The preprocessing and dims of a head.

        With explicit dims (``train.py``'s :func:`~runner.build.make_policy`), they are written into the
        config's features; without (``Head(config)``, ``from_pretrained``, ``lerobot-train``), they are read
        from them. A missing ``preprocess`` module is built from ``config.preprocess`` (which then holds the node).
        ``depth(preprocess)``: whether the head reads ``observation.depth.<cam>`` (default: the preprocessing's
        ``requires_depth``).
        """
        if preprocess is None:
            node = preprocess_node(config.preprocess)
            config.preprocess = node
            preprocess = build_preprocess(node)
        cams = list(preprocess.cameras)
        if state_dim is None or action_dim is None or image_size is None:
            if state_dim is not None or action_dim is not None or image_size is not None:
                raise ValueError("give state_dim, action_dim and image_size together (or none: read from config features); "
                                 f"got {state_dim}, {action_dim}, {image_size}")
            state_dim, action_dim, image_size = config.dims(cams)
        else:
            uses = bool(getattr(preprocess, "requires_depth", False)) if depth is None else depth(preprocess)
            config.set_dims(cams, state_dim, action_dim, tuple(image_size), uses)
        return preprocess, int(state_dim), int(action_dim), tuple(int(s) for s in image_size)  # type: ignore[return-value]

    @staticmethod
    def _lerobot_stats(config: Any, dataset_stats: Mapping[str, Mapping[str, Any]] | None,
                       dataset_meta: Any | None) -> dict[str, dict[str, Any]] | None:
        """Min / max stats from ``lerobot-train``'s ``dataset_stats`` (relative actions: recomputed from the
        dataset ``dataset_meta`` describes, as :func:`~policies.stats.compute_stats` does for train.py)."""
        if dataset_stats is None:
            return None
        if getattr(config, "action_mode", "absolute") == "relative":
            if dataset_meta is None:
                raise ValueError("policy.action_mode=relative needs the dataset (dataset_meta) to compute relative action stats")
            return compute_stats(LeRobotDataset(dataset_meta.repo_id, root=dataset_meta.root), config)
        return {k: {s: dataset_stats[k][s] for s in ("min", "max")} for k in (STATE, ACTION)}

    def get_optim_params(self) -> list[nn.Parameter]:
        """The trainable parameters (the frozen reconstruction excluded), as train.py optimises them."""
        return [p for p in self.parameters() if p.requires_grad]  # type: ignore[attr-defined]

    def _save_pretrained(self, save_directory: Path, state_dict: Mapping[str, Tensor] | None = None) -> None:
        """``config.json`` (:func:`config_dict`, what train.py's checkpoints store) + ``model.safetensors``
        (``state_dict`` or this module's), without the frozen, rebuildable reconstruction (as the checkpoints)."""
        (Path(save_directory) / "config.json").write_text(json.dumps(config_dict(self.config), indent=4))
        sd = policy_state_dict(self, state_dict)  # type: ignore[arg-type]
        sd = {k: v.detach().cpu().contiguous() for k, v in sd.items()}
        total = sum(t.numel() * t.element_size() for t in sd.values())
        save_torch_state_dict(sd, str(save_directory), max_shard_size=max(total, 1))

    @classmethod
    def _load_as_safetensor(cls, model: Any, model_file: str, map_location: str, strict: bool) -> Any:
        """Weights from ``model_file``; ValueError when they do not fit (only the frozen reconstruction may be absent)."""
        load_weights(model, load_file(model_file, device="cpu"), model_file)
        return model


# ------------------------------------------------------------------ a trained head as its config
def config_dict(config: PreTrainedConfig) -> dict[str, Any]:
    """``config`` as the JSON object LeRobot's ``config.json`` holds (``PreTrainedConfig._save_pretrained`` writes
    exactly this): ``type``, the hyper-parameters, ``preprocess`` (the Hydra node) and the features (the dims)."""
    return json.loads(json.dumps(draccus.encode(config, PreTrainedConfig)))  # plain lists, as config.json reads back


def config_from_dict(data: Mapping[str, Any], where: str = "policy config") -> PreTrainedConfig:
    """The config a :func:`config_dict` describes (as ``PreTrainedConfig.from_pretrained`` parses ``config.json``);
    ValueError naming ``where`` without a registered ``type``."""
    d = dict(data)
    kind = d.pop("type", None)
    try:
        cls = PreTrainedConfig.get_choice_class(kind)
    except Exception:  # noqa: BLE001 - draccus raises its own error types
        raise ValueError(f"{where} must name a registered policy type (e.g. argus_dp, argus_dda); got type={kind!r}") from None
    return draccus.decode(cls, d)


def policy_class(config: PreTrainedConfig) -> type[nn.Module]:
    """The policy class of a config (``argus_dp`` -> :class:`~policies.dp.DPPolicy`), as LeRobot resolves it:
    ``policy_class(config)(config)`` is a head built from its config alone; train.py passes the parts it built."""
    return get_policy_class(config.type)
