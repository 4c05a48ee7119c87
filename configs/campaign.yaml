# Landing campaigns (python -m groundstation campaign). Units in the names; positions NED relative
# to the pad centre. Command-line flags and --set KEY=VALUE override any field.
trials: 10
condition: day
seed: 0
workers: auto              # SITL+companion pairs: auto = one per CPU core (the fastest on 2 cores), or 1-10
clock: lockstep            # realtime | lockstep (lockstep: faster than real time and bit-reproducible)
model: models/helipad_robust.pt   # the companion's default detector (companion.config.DEFAULT_MODEL)
out_dir: out/campaign
first_instance: 0          # worker k runs instance first_instance+k (keys vtol/{instance+1}); ports are always free ones
progress: true

start:                     # the paper: uniform within +-40 m of the pad and 20-120 m above it
  half_range_xy_m: 40.0
  height_min_m: 20.0
  height_max_m: 120.0
  yaw_deg: 0.0
  yaw_half_range_deg: 0.0

scoring:                   # success iff within 4 m horizontally and 1 m vertically at the end
  success_radius_xy_m: 4.0
  success_tol_z_m: 1.0
  rest_height_m: 1.2       # truth (CG) height above the ground when standing on the gear (vehicle gear.height_m)
  contact_margin_m: 0.05
  crash_speed_m_s: 3.0
  crash_tilt_deg: 60.0

trial:
  timeout_sim_s: 150.0
  hung_wall_s: 60.0        # over each such wall window sim time must advance by at least min_sim_rate x window
  min_sim_rate: 0.05
  control_timeout_s: 10.0
  align_period_s: 2.0      # reset on a multiple of the SITL frame/truth/telemetry periods: same schedule every trial
  ready_timeout_s: 180.0

probe:                     # the paper's detection confidence from the extreme start
  enabled: true
  start_ned_m: [40.0, 40.0, -120.0]
  duration_sim_s: 3.0

processes:
  sitl_config: null
  companion_config: null
  staging_ned_m: [0.0, 0.0, -30.0]
  no_camera: false
  restart_companion_each_trial: false  # one companion per pair; each 'land' restarts its landing afresh
  start_retries: 2          # a child that fails to start before its trial begins is retried (logged, counted)
  stop_timeout_s: 5.0
  companion_stop_grace_s: 1.0
  lockstep_sitl_overrides:  # lockstep only: merged into the SITL config (a derived YAML under out/configs/)
    clock.ack_timeout_s: 10.0
    clock.physics_steps_per_tick: 5   # autopilot at 40 Hz over the 200 Hz physics: 3x the sim speed
    # Every frame's own telemetry (position, attitude, range, landed state at t_k) goes out before it at
    # 10 Hz whatever these say; the periodic streams between frames steer nothing in lockstep.
    mavlink.rates_hz.LOCAL_POSITION_NED: 5.0
    mavlink.rates_hz.GLOBAL_POSITION_INT: 5.0
    mavlink.rates_hz.ATTITUDE: 5.0
    mavlink.rates_hz.ATTITUDE_QUATERNION: 5.0
    mavlink.rates_hz.DISTANCE_SENSOR: 5.0
    mavlink.rates_hz.EXTENDED_SYS_STATE: 2.0
    mavlink.rates_hz.SYS_STATUS: 2.0
    mavlink.rates_hz.GPS_RAW_INT: 2.0
    mavlink.rates_hz.ALTITUDE: 2.0
  lockstep_camera_overrides:  # lockstep only: merged into the camera config
    encoding: bgr8           # raw pixels on loopback: no JPEG encode/decode (realtime keeps JPEG)
  lockstep_companion_overrides:  # lockstep waits for the companion: wall-clock camera/pose timeouts only add noise
    camera.stale_after_s: 5.0
    link.pose_wait_s: 2.0
    link.telemetry_rate_hz: 5.0   # what MAVSDK asks for (SET_MESSAGE_INTERVAL) on the offboard link
    detector.runtime: onnx        # the same weights in onnxruntime (exported once, cached): ~45% less CPU per frame
  extra_sitl_args: []
  extra_companion_args: []
