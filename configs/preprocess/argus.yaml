# ARGUS: all cameras re-rendered from the canonical camera (one view).
_target_: policies.preprocess.ArgusPreprocess
cameras: ${dataset.cameras}
use_depth: null                 # null: whatever the reconstruction needs
append_mask: false
features: 0                     # >0: a learned FeatureEncoder's C channels splatted beside RGB, trained by the policy loss
crop_ratio: ${oc.select:dataset.canonical.crop_ratio,null}   # the head's random crop of this view when policy.crop_ratio is null (null: 0.9)
layer:
  _target_: argus.ARGUS
  reconstruction: ${reconstruction}
  canonical: ${canonical}
  align_mode: pair
  workspace: ${dataset.workspace}
  radius_world: ${oc.select:dataset.splat_radius_m,null}   # metres (null: the renderer's 0.75 px)
