# A lost camera (argus_bench.faults.DropoutFault): one camera, drawn per episode, delivers a black image
# (all-zero uint8) and zero (invalid) depth for `fraction` of the steps, in bursts of burst_steps control steps
# (each burst out with probability fraction; 1.0 = the whole episode). Its calibration stays known.
name: dropout
severity: 0                     # 0 = no fault; k = entry k of severities (1-based)
burst_steps: 10
severities:
  - {fraction: 0.2}
  - {fraction: 1.0}
