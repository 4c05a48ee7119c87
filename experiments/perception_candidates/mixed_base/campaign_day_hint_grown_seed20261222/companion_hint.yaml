# The companion computer (python -m companion). Units in field names; see companion/config.py for
# every field's bounds and meaning. Flags (--mavlink, --camera, --model, ...) override these.
link:
  instance: 0
  mavlink_url: ""          # "" -> udpin://0.0.0.0:{14540+N}; real PX4: serial:///dev/ttyACM0:921600
  zenoh_connect: ""        # "" -> tcp/127.0.0.1:{7447+N}
  connect_timeout_s: 60.0
  telemetry_rate_hz: 50.0
  camera_above_range_zero_m: 1.2   # the SITL rangefinder reads the gear height
  pose_wait_s: 0.25
camera:
  source: zenoh            # or opencv:0 / opencv:/dev/video0 / opencv:rtsp://...
  nominal_period_s: 0.1     # the controller's dt for the first frame (later: stamp differences)
  stale_after_s: 0.5
  fov_deg: 90.0            # OpenCV sources only (Zenoh frames carry their intrinsics)
detector:
  model_path: models/helipad_robust.pt   # companion.config.DEFAULT_MODEL: the validated fine-tune (docs/experiment.md)
  min_confidence: 0.25
  num_threads: 1           # torch threads: on a shared 2-core computer, 2 threads spin against the SITL
  pad_side_m: 20.0         # the touchdown square; detections of another size at the vehicle's height are ignored
  size_gate_ratio: 2.0
  pad_hint_ne_m: [0.0, 0.0]  # the landing site's survey (north, east in local NED, m), if known: detections
  pad_hint_radius_m: 15.0  # whose box centre casts farther than 15 m + 0.2 m per metre of height from it
  pad_hint_radius_per_m: 0.2   # are ignored (not the target); the gate grows with the cast's error
  merge_iou: 0.3           # boxes left that overlap by more than this IoU, or lie one 80% inside the other,
  merge_nested_ios: 0.8    # are one pad (its marking, the pad, its pavement): one box, the best's centre
  integrate_frames: 5       # dark frames: detect on the median of the last 5, aligned on the ground (night rain)
tracker:                   # SORT, paper values
  max_age: 10
  min_hits: 3
  iou_threshold: 0.3
control:
  horizontal: {kp: 0.4, ki: 0.02, kd: 0.1, integral_limit_m_s: 0.5, derivative_tau_s: 0.3}
  vertical: {kp: 0.6, ki: 0.0, kd: 0.0, integral_limit_m_s: 0.5, derivative_tau_s: 0.3}
  max_horizontal_speed_m_s: 1.0
  max_descent_speed_m_s: 2.0
  max_climb_speed_m_s: 1.0
  max_accel_m_s2: 1.0
  align_cone_deg: 10.0
  target_box_frac: 0.9
  handover_size_ratio: 0.9
  final_descent_speed_m_s: 1.0
  touchdown_speed_m_s: 0.5
  flare_range_m: 4.0
  pad_estimate_alpha: 0.3
mission:
  auto_land: false
  takeoff_if_on_ground: true
  takeoff_height_m: 30.0
  takeoff_done_frac: 0.9
  offboard_retry_s: 2.0
  acquire_hold_s: 2.0
  search_height_m: 60.0     # nothing seen: climb or descend to here (the view covers the start box)
  search_speed_m_s: 1.5
  search_height_tol_m: 1.0
  lost_after_s: 1.0
  coast_between_fixes: true     # unseen, not yet lost: the last fix's command goes on (night: fixes in some frames only)
  blind_final_max_height_m: 30.0  # lost this low while aligned: final descent on the last pad estimate
  final_handover_height_m: 30.0   # aligned this low: final descent on the pad estimate (the detector is weak
                                  # nearer: by day it fools itself below ~15 m, at night it loses the pad at ~25 m)
  touchdown_range_m: 0.6
  landed_disarm_wait_s: 5.0
  min_step_s: 0.001
  max_step_s: 1.0
status:
  rate_hz: 10.0
