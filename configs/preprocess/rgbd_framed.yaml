# The protocol's raw-view option framed64 for the RGB-D rows (dp_rgbd): preprocess=none_framed's window on each raw view,
# the sensor depth cropped with the same window, nearest-neighbour (policies.framing). Record the views at 128 px:
#   python train.py experiment=cpu row=dp_rgbd preprocess=rgbd_framed dataset.generate.image_size=128 dataset.default_root=DIR
defaults:
  - rgbd

frame:
  box: ${dataset.canonical.box}
  margin: ${dataset.canonical.margin}
  size: [64, 64]
