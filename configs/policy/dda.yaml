# 3D Diffuser Actor (Ke et al. 2024): policies.dda.DDAConfig (LeRobot type argus_dda).
# preprocess=none: scene from sensor depth (classical 3DDA); preprocess=argus: ARGUS's aligned cloud.
# Every field and its default come from the dataclass: the node schema/policy/dda that `import policies` registers
# (runner.schemas). Only what differs is set here: the dataset's workspace and yaw dimension.
defaults:
  - optional /schema/policy@_here_: dda  # optional: composing without `import policies` gives just the lines below
  - _self_

_target_: policies.dda.DDAConfig
workspace: ${dataset.workspace}
yaw_dim: ${oc.select:dataset.yaw_dim,null}
