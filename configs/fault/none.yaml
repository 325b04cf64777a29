# No fault: every episode exactly as in a clean run (argus_bench/faults.py).
#   python eval.py checkpoint=... fault=<none|extrinsic|intrinsic|depth|dropout> fault.severity=<k>
name: none
severity: 0                     # 0 = no fault; k = entry k of severities (1-based)
severities: []
