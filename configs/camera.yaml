# The belly camera (sitl/camera/config.py documents every field, unit and range).
width_px: 448            # like the paper: 448 x 448, 90 deg horizontal FOV, 10 Hz
height_px: 448
fov_h_deg: 90.0
rate_hz: 10.0
mount_body_m: [0.0, 0.0, 1.2]   # lens position in body FRD, m (under the fuselage)
jpeg_quality: 88
encoding: jpeg
sensor:
  exposure_ref_s: 0.001  # 1 ms at gain 1 maps radiance 1 (white in full sun) to full scale
  exposure_min_s: 2.0e-5
  exposure_max_s: 0.02   # auto-exposure: up to 20 ms (motion blur grows), then gain
  gain_max: 16.0         # then up to 16x analog gain (noise grows)
  ae_target: 0.42
  full_well: 2500.0      # photo-electrons at full scale: shot noise
  read_noise: 0.0025
  vignetting: 0.35
  max_blur_px: 31
