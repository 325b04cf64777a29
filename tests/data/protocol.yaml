# A fixture protocol for the tests (the study's own will be configs/study/protocol.yaml, study.protocol.load_protocol).
# A protocol cell records: these layouts and plan, the recipe below for its benchmark (a row of another head:
# <recipe>_<head>) with no override beyond the cell's own, and training code that was one clean commit.
layouts: sealed
episodes_per_region: 30
regions: [fixed, a, b, c, d, e]
experiments:
  tabletop: cpu
  metaworld: cpu_metaworld
steps:
  metaworld: 3500
methods: [dp_none, dp_argus, dp_kyc_absolute_ray_scaled, dp_vista_depth]
