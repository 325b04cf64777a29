# DP3's observation (Ze et al. 2024; policies.preprocess.PointCloudPreprocess): the sensor-depth cloud of all cameras
# lifted with the calibration into the robot base frame, cropped to the dataset's workspace box, farthest-point
# sampled to num_points; xyz only. The DP head encodes it with DP3's point encoder (policies/dp/point_encoder.py).
_target_: policies.preprocess.PointCloudPreprocess
_convert_: all
cameras: ${dataset.cameras}
num_points: 512                 # DP3 uses 512 or 1024; 512 for the CPU recipe
workspace: ${oc.select:dataset.workspace,null}   # [[x0, y0, z0], [x1, y1, z1]] metres (null: no crop)
depth_stride: 1                 # every pixel (64 px, 2 cameras: 8192 points before the crop)
