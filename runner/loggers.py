"""Experiment loggers selected by ``logger=wandb|none`` (built with ``_target_``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


class NullLogger:
    """Logs nothing (``logger=none``)."""

    run_id: str | None = None

    def start(self, config: Mapping[str, Any], output_dir: str, run_id: str | None = None) -> None:
        pass

    def log(self, metrics: Mapping[str, float], step: int) -> None:
        pass

    def finish(self) -> None:
        pass


class WandbLogger(NullLogger):
    """Weights & Biases (``logger=wandb``); ``mode`` is ``online``, ``offline`` or ``disabled``.

    On resume the stored run id is reused (``resume="allow"``) so the curve continues in one run.
    """

    def __init__(self, project: str = "argus", entity: str | None = None, mode: str = "online",
                 name: str | None = None, group: str | None = None, tags: list[str] | None = None) -> None:
        if mode not in ("online", "offline", "disabled"):
            raise ValueError(f"logger.mode must be 'online', 'offline' or 'disabled'; got {mode!r}")
        self.kw = dict(project=project, entity=entity, mode=mode, name=name, group=group, tags=list(tags or []))
        self.run = None

    def start(self, config: Mapping[str, Any], output_dir: str, run_id: str | None = None) -> None:
        import wandb

        self.run = wandb.init(config=dict(config), dir=output_dir, id=run_id, resume="allow" if run_id else None, **self.kw)
        self.run_id = getattr(self.run, "id", None)

    def log(self, metrics: Mapping[str, float], step: int) -> None:
        if self.run is not None:
            self.run.log(dict(metrics), step=step)

    def finish(self) -> None:
        if self.run is not None:
            self.run.finish()
            self.run = None
