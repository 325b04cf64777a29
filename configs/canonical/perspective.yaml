_target_: argus.CanonicalCamera.look_at
eye: ${dataset.canonical.eye}
target: ${dataset.canonical.target}
fov_deg: ${dataset.canonical.fov_deg}
image_size: ${dataset.canonical.image_size}
learnable: false              # true: the policy loss moves the pose and focal length (within CanonicalCamera's limits)
