# Classical DP: the raw camera images, one encoder per camera.
_target_: policies.preprocess.NonePreprocess
cameras: ${dataset.cameras}
