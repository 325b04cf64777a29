# VISTA-style novel-view augmentation (Tian et al. 2024) for the fixed regime. ZeroNVS is not available:
# views are re-rendered from the simulator's depth with argus.render.splat. Training only.
_target_: policies.preprocess.VistaPreprocess
cameras: ${dataset.cameras}
p: 0.5
arc_deg: 30.0
elevation_deg: 10.0
translate_m: 0.03
