# @package _global_
# Study row dda_argus: 3D Diffuser Actor on ARGUS's aligned cloud.
#   python train.py experiment=cpu_dda row=dda_argus dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dda_argus
defaults:
  - override /policy: dda
  - override /preprocess: argus

method: dda_argus
row:                            # read by study/ (grid and tables), not by training
  label: "3D Diffuser Actor on ARGUS's cloud"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 90
  head: dda                     # recipe: experiment=<experiment>_dda (cpu_dda)
  default: false
