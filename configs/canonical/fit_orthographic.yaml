# Orthographic canonical camera framing the dataset's canonical box (argus.CanonicalCamera.orthographic_fit).
_target_: argus.CanonicalCamera.orthographic_fit
workspace: ${dataset.canonical.box}
direction: ${dataset.canonical.direction}
image_size: ${dataset.canonical.image_size}
margin: ${dataset.canonical.margin}
learnable: false              # true: the policy loss moves the pose and focal length (within CanonicalCamera's limits)
