_target_: argus.CanonicalCamera.orthographic_look_at
eye: ${dataset.canonical.eye}
target: ${dataset.canonical.target}
extent: ${dataset.canonical.extent}
image_size: ${dataset.canonical.image_size}
learnable: false              # true: the policy loss moves the pose and focal length (within CanonicalCamera's limits)
