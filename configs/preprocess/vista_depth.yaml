# vista_depth: VISTA-style novel-view augmentation (Tian et al. 2024) for the fixed regime, with the views
# re-rendered from the simulator's *sensor depth* by argus.render.splat instead of ZeroNVS (not available here):
# an oracle-depth upper bound on VISTA's augmentation. Training only; identity at inference.
_target_: policies.preprocess.VistaDepthPreprocess
cameras: ${dataset.cameras}
p: 0.5
arc_deg: 30.0
elevation_deg: 10.0
translate_m: 0.03
