# Classical DP: the raw camera images, one encoder per camera.
_target_: policies.preprocess.NonePreprocess
cameras: ${dataset.cameras}
# Framed views (the protocol's framed64): preprocess=none_framed, or on this preset
#   '+preprocess.frame={box: ${dataset.canonical.box}, margin: ${dataset.canonical.margin}, size: [64, 64]}'
# (policies.framing; left out here, not null, so the checkpoints trained before it keep their signature)
