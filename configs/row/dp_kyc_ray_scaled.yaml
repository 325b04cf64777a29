# @package _global_
# Study row dp_kyc_ray_scaled: dp_kyc_faithful (KYC as its code) with the ray channels scaled by 0.1. Under Adam the
# stem's ray weights move as fast as its RGB weights, so the rays' input scale sets how fast their term grows; with
# constant rays (fixed regime) that term is a positional pattern as strong as the image's before the spatial softmax
# (stem probe) and costs KYC its own cameras (7/10 against plain DP's 10/10). A deviation from KYC's code (unscaled).
#   python train.py experiment=cpu row=dp_kyc_ray_scaled dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc_ray_scaled
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc_ray_scaled
preprocess:
  shared_encoder: true
  ray_scale: 0.1
policy:
  crop_mode: resized
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC as its code, rays x 0.1"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 63
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # a diagnosis: the tables show it, the bar chart does not
