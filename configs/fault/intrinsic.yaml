# Focal-length miscalibration (argus_bench.faults.IntrinsicFault): each camera's fx, fy as the policy is told
# them scaled by 1 + s * delta, s = +-1 drawn per camera and episode; principal point kept.
name: intrinsic
severity: 0                     # 0 = no fault; k = entry k of severities (1-based)
severities:
  - {delta: 0.01}
  - {delta: 0.03}
  - {delta: 0.05}
