# Perspective canonical camera placed so the dataset's canonical box fills the frame (argus.CanonicalCamera.fit).
_target_: argus.CanonicalCamera.fit
workspace: ${dataset.canonical.box}
direction: ${dataset.canonical.direction}
image_size: ${dataset.canonical.image_size}
fov_deg: ${dataset.canonical.fov_deg}
margin: ${dataset.canonical.margin}
learnable: false              # true: the policy loss moves the pose and focal length (within CanonicalCamera's limits)
