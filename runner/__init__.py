"""The run machinery behind ``train.py`` and ``eval.py``, above the heads (:mod:`policies`) and below the study.

- :mod:`runner.datasets`: a run's dataset, made explicitly (generated when it is the config's own root) then opened;
- :mod:`runner.build`: dataset + preprocessing + head from a composed config;
- :mod:`runner.train_loop`: the training loop (exact resume, EMA, checkpoints, the final evaluation);
- :mod:`runner.closed_loop`: a checkpoint or LeRobot policy evaluated in a benchmark (``eval.py``);
- :mod:`runner.checkpoint`, :mod:`runner.export`: the training checkpoint and LeRobot's ``pretrained_model/``;
- :mod:`runner.view_cache`: the canonical-view cache (``python -m runner.view_cache``);
- :mod:`runner.frames`, :mod:`runner.distributed`, :mod:`runner.loggers`, :mod:`runner.schemas`, :mod:`runner.errors`,
  :mod:`runner.provenance`: in-memory frames, DDP, loggers, the heads' Hydra schemas, one-line errors, the recipe record.
"""
