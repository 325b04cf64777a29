# A structured-light / active-stereo depth sensor (argus_bench.faults.DepthFault, corrupt_depth), per step.
# Noise: Intel RealSense D400 series product family datasheet (Intel doc. 337029), "Depth Quality Metrics":
#   depth RMS error = distance^2 x subpixel / (focal_px x baseline),
#   D435: baseline 50 mm, subpixel 0.08, focal_px = 0.5 x 848 / tan(87 deg / 2) = 446.8 (848 px-wide depth stream)
#   -> 1.12 mm at 0.56 m, 2.29 mm at 0.8 m (the tabletop's range). noise: multiples of that curve.
# Invalid pixels (depth 0, the project's "no measurement"), found on the true depth:
#   - discontinuities: the background side of every depth step a 4-neighbour's jump in inverse depth exceeds the
#     surface's own slope by edge_rel (0.03 = a 1.8 cm step at 0.6 m), dilated by the matching window's half-width
#     in image pixels (0 at 64 px, 1 at 128 px);
#   - stereo occlusion shadow: background the right imager (at +x by the baseline) cannot see, fx b (1/z_near -
#     1/z_far) pixels at the left of every nearer surface; and the datasheet's "invalid depth band" at the left
#     of the image (a pixel whose match falls outside the right image: fx b / z pixels);
#   - out of range (below Min-Z 0.28 m, beyond 10 m);
#   - random holes: blobs (~hole_size x image width across, a smooth random field thresholded), exactly
#     `holes` of each image, growing with the level (dark, specular and textureless surfaces' dropouts).
# Then 1 mm quantisation (the D400 default depth unit).
name: depth
severity: 0                     # 0 = no fault; k = entry k of severities (1-based)
severities:
  - {noise: 1, holes: 0.01}
  - {noise: 2, holes: 0.02}
  - {noise: 4, holes: 0.05}
  - {noise: 8, holes: 0.10}
sensor:                         # argus_bench.faults.DepthSensor (the D435)
  baseline_m: 0.050
  subpixel: 0.08
  hres: 848
  hfov_deg: 87.0
  quantum_m: 0.001
  min_range_m: 0.28
  max_range_m: 10.0
  edge_rel: 0.03
  window_px: 7
  invalid_band: true
  hole_size: 0.06
