# @package _global_
# Study row dda_none: 3D Diffuser Actor on the scene lifted from sensor depth (classical 3DDA).
#   python train.py experiment=cpu_dda row=dda_none dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dda_none
defaults:
  - override /policy: dda
  - override /preprocess: none

method: dda_none
row:                            # read by study/ (grid and tables), not by training
  label: "3D Diffuser Actor on sensor depth"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 100
  head: dda                     # recipe: experiment=<experiment>_dda (cpu_dda)
  default: false
