_target_: argus.CanonicalCamera.look_at
eye: ${dataset.canonical.eye}
target: ${dataset.canonical.target}
fov_deg: ${dataset.canonical.fov_deg}
image_size: ${dataset.canonical.image_size}
