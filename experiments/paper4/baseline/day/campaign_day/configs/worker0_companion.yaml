# derived from /work/main/configs/companion.yaml by the ground station: {'camera.stale_after_s': 5.0, 'link.pose_wait_s': 2.0, 'link.telemetry_rate_hz': 5.0, 'detector.runtime': 'onnx'}
camera:
  fov_deg: 90.0
  nominal_period_s: 0.1
  source: zenoh
  stale_after_s: 5.0
control:
  align_cone_deg: 10.0
  final_descent_speed_m_s: 1.0
  flare_range_m: 4.0
  handover_size_ratio: 0.9
  horizontal:
    derivative_tau_s: 0.3
    integral_limit_m_s: 0.5
    kd: 0.1
    ki: 0.02
    kp: 0.4
  max_accel_m_s2: 1.0
  max_climb_speed_m_s: 1.0
  max_descent_speed_m_s: 2.0
  max_horizontal_speed_m_s: 1.0
  pad_estimate_alpha: 0.3
  target_box_frac: 0.9
  touchdown_speed_m_s: 0.5
  vertical:
    derivative_tau_s: 0.3
    integral_limit_m_s: 0.5
    kd: 0.0
    ki: 0.0
    kp: 0.6
detector:
  integrate_frames: 5
  merge_iou: 0.3
  merge_nested_ios: 0.8
  min_confidence: 0.25
  model_path: models/helipad_robust.pt
  num_threads: 1
  pad_hint_ne_m: null
  pad_hint_radius_m: 15.0
  pad_hint_radius_per_m: 0.2
  pad_side_m: 20.0
  runtime: onnx
  size_gate_ratio: 2.0
link:
  camera_above_range_zero_m: 1.2
  connect_timeout_s: 60.0
  instance: 0
  mavlink_url: ''
  pose_wait_s: 2.0
  telemetry_rate_hz: 5.0
  zenoh_connect: ''
mission:
  acquire_hold_s: 2.0
  auto_land: false
  blind_final_max_height_m: 30.0
  coast_between_fixes: true
  final_handover_height_m: 30.0
  landed_disarm_wait_s: 5.0
  lost_after_s: 1.0
  max_step_s: 1.0
  min_step_s: 0.001
  offboard_retry_s: 2.0
  search_height_m: 60.0
  search_height_tol_m: 1.0
  search_speed_m_s: 1.5
  takeoff_done_frac: 0.9
  takeoff_height_m: 30.0
  takeoff_if_on_ground: true
  touchdown_range_m: 0.6
status:
  rate_hz: 10.0
tracker:
  iou_threshold: 0.3
  max_age: 10
  min_hits: 3
