# The protocol's raw-view option framed64 (configs/study/protocol.yaml, search): plain DP's raw cameras, each view
# cropped to the projection of the dataset's canonical box grown by the canonical camera's margin (as tightly as the
# canonical camera frames it: the box fills 1 - 2 margin of the binding axis, centred, square) and resized to 64 px,
# per frame from its own calibration (policies.framing). Record the views at 128 px:
#   python train.py experiment=cpu row=dp_none preprocess=none_framed dataset.generate.image_size=128 dataset.default_root=DIR
# The same on any raw-camera preset: +preprocess.frame='{box: ${dataset.canonical.box}, margin: ${dataset.canonical.margin}, size: [64, 64]}'
defaults:
  - none

frame:
  box: ${dataset.canonical.box}
  margin: ${dataset.canonical.margin}
  size: [64, 64]
