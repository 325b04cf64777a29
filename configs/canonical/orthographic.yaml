_target_: argus.CanonicalCamera.orthographic_look_at
eye: ${dataset.canonical.eye}
target: ${dataset.canonical.target}
extent: ${dataset.canonical.extent}
image_size: ${dataset.canonical.image_size}
