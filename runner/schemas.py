"""The heads' configs as Hydra nodes: ``schema/policy/dp`` and ``schema/policy/dda`` in Hydra's ConfigStore,
generated from the dataclasses (:func:`policies.base.hydra_node`), so that the defaults live in one place.

``configs/policy/{dp,dda}.yaml`` list them (``optional``) in their defaults and set only what differs;
``policy.<field>=...`` overrides work and a misspelt field is a composition error. Importing :mod:`policies`
registers them (train.py imports this module before composing); a tool that composes ``configs/train.yaml``
without it still composes, with only the YAML's keys under ``policy`` (the same head: the rest are defaults).
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

from policies.base import hydra_node
from policies.dda.configuration_dda import DDAConfig
from policies.dp.configuration_dp import DPConfig

__all__ = ["register"]


def register() -> None:
    """Store (or refresh) the nodes; idempotent."""
    cs = ConfigStore.instance()
    for name, cls in (("dp", DPConfig), ("dda", DDAConfig)):
        cs.store(group="schema/policy", name=name, node=hydra_node(cls))


register()
