# derived from /work/main/configs/camera.yaml by the ground station: {'encoding': 'bgr8'}
encoding: bgr8
fov_h_deg: 90.0
height_px: 448
jpeg_quality: 88
mount_body_m:
- 0.0
- 0.0
- 1.2
rate_hz: 10.0
sensor:
  ae_target: 0.42
  exposure_max_s: 0.02
  exposure_min_s: 2.0e-05
  exposure_ref_s: 0.001
  full_well: 2500.0
  gain_max: 16.0
  max_blur_px: 31
  read_noise: 0.0025
  vignetting: 0.35
width_px: 448
