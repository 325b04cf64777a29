# Diffusion Policy (Chi et al. 2023) on LeRobot's modules: policies.dp.DPConfig (LeRobot type argus_dp).
# Every field and its default come from the dataclass: the node schema/policy/dp that `import policies` registers
# (runner.schemas; field docs in DPConfig's docstring). Only what differs is set here. Override on the
# command line, e.g. policy.horizon=8 policy.augment_degrees=5; a misspelt field is an error.
defaults:
  - optional /schema/policy@_here_: dp   # optional: composing without `import policies` gives just the lines below
  - _self_

_target_: policies.dp.DPConfig
