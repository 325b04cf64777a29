# RGB-D raw cameras: each raw image with its sensor depth as a fourth channel (policies.preprocess.RGBDPreprocess),
# one encoder per camera as plain DP; the head's random crop cuts RGB and depth with one window.
# Depth channel = clamp((d - lo) / (hi - lo), 0, 1) over this fixed metric range; 0 = no measurement.
_target_: policies.preprocess.RGBDPreprocess
cameras: ${dataset.cameras}
depth_range: [0.0, 2.0]         # metres -> [0, 1]: the scene (0.4-1.5 m from both benchmarks' cameras) in (0.2, 0.75)
# Framed views (the protocol's framed64): preprocess=rgbd_framed, or on this preset
#   '+preprocess.frame={box: ${dataset.canonical.box}, margin: ${dataset.canonical.margin}, size: [64, 64]}'
# (policies.framing; left out here, not null, so the checkpoints trained before it keep their signature)
