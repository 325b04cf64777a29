# A bumped camera (argus_bench.faults.ExtrinsicFault): what the policy is told of each camera's T_world_cam is
# rotated by exactly rotation_deg about a uniformly random axis through the camera centre (world frame) and moved
# by exactly translation_cm in a uniformly random direction; fixed per episode, cameras independent. The
# simulator's cameras stay put.
name: extrinsic
severity: 0                     # 0 = no fault; k = entry k of severities (1-based)
severities:
  - {translation_cm: 0.5, rotation_deg: 0.5}
  - {translation_cm: 1.0, rotation_deg: 1.0}
  - {translation_cm: 2.0, rotation_deg: 2.0}
  - {translation_cm: 5.0, rotation_deg: 5.0}
