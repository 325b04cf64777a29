# The fixture protocol's frozen recipes (tests/data/protocol.yaml's recipes_file).
experiments:
  tabletop: cpu
  metaworld: cpu_metaworld
steps:
  metaworld: 3500
