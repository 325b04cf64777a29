# Classical DP: the raw camera images, one encoder per camera.
_target_: policies.preprocess.NonePreprocess
cameras: ${dataset.cameras}
frame: null                     # or {box, margin, size}: each raw view cropped to the canonical box's projection with the
                                # canonical margin, resized to size (policies.framing); preset preprocess=none_framed
