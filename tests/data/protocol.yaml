# A fixture protocol for the tests, in the shape of the study's configs/study/protocol.yaml (study.protocol.load_protocol),
# with its frozen recipes in tests/data/recipes.yaml. A protocol cell records: these layouts and plan, the recipe of its
# benchmark (a row of another head: <recipe>_<head>) with no override beyond the cell's own, and one clean commit.
version: 1
seeds: [0, 1, 2]
benchmarks:
  tabletop:
    tasks: [pick_place]
    regimes: [fixed, diverse]
    rows: [dp_none, dp_argus, dp_kyc_absolute_ray_scaled, dp_vista_depth]
  metaworld:
    tasks: [pick-place-v3]
    regimes: [fixed, diverse]
    rows: [dp_argus, dp_none]
layouts:
  validation: {family: shared, seed: 1, episodes_per_region: 10, regions: [fixed, a, b, c, d, e]}
  test: {family: sealed, seed: 0, episodes_per_region: 30, regions: [fixed, a, b, c, d, e]}
recipes_file: tests/data/recipes.yaml
