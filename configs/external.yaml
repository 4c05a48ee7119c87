# A landing against an external autopilot (python -m groundstation launch --external-autopilot;
# groundstation/external/config.py documents every field, its unit and bounds).
instance: 0
mavlink_url: null            # GCS link (default udpin:0.0.0.0:14550+N: PX4 SITL sends there)
companion_mavlink_url: null  # default udpin://0.0.0.0:14540+N (PX4 SITL's offboard-API port)
pose_port: null              # the camera server listens here; this station forwards the GCS stream to it
zenoh_port: null
start_ned_m: [10.0, 0.0, -30.0]
yaw_deg: 0.0
trials: 1                    # landings in a row; each one takes off again from where the last landed
starts: null                 # or a box like configs/campaign.yaml's start: each trial's start drawn (seed);
                             # --start-box S draws from that box scaled by S
max_consecutive_failures: 3  # stop the run cleanly after this many failed trials in a row
pad_offset_ned_m: [0.0, 0.0, 0.0]
condition: day
seed: 0
model: models/helipad_robust.pt   # the companion's default detector (companion.config.DEFAULT_MODEL)
companion_config: null
land_timeout_s: 150.0
ready_timeout_s: 180.0
command_timeout_s: 5.0
readiness:                   # before each arming, as a ground station does (groundstation/external/ready.py)
  timeout_s: 60.0            # bound of the wait for readiness and of the retries (--ready-timeout-s)
  heartbeat_timeout_s: 3.0
  position_timeout_s: 2.0    # PX4 streams local/global position only while its estimate is valid
  require_companion: true    # the companion's status must say its MAVLink link is up
  rest_s: 1.0                # at rest (ON_GROUND) this long before the ground is read
  rest_speed_m_s: 0.2
  retry_initial_s: 0.5       # TEMPORARILY_REJECTED: retried after 0.5, 1, 2, 4, 4 ... s
  retry_max_s: 4.0
  baro_rate_hz: 4.0          # ALTITUDE (barometer) asked at this rate: the vertical score
  baro_rest_s: 1.5           # barometer averaged this long at rest after each landing
  statustext_window_s: 5.0   # the autopilot's STATUSTEXT this long before a refusal goes into its error
positioning:
  takeoff_height_m: 5.0      # then fly to the start point in offboard position control
  setpoint_rate_hz: 10.0
  gain_1_s: 0.4              # velocity setpoint per metre of error, clipped to the limits below
  max_speed_xy_m_s: 3.0
  max_speed_z_m_s: 2.0
  arrive_tol_m: 1.0
  settle_speed_m_s: 0.3
  settle_s: 2.0
  timeout_s: 180.0
scoring:
  success_radius_xy_m: 4.0
  success_tol_z_m: 1.0
  rest_height_m: 1.2         # local z of the vehicle standing on its gear: our SITL's CG; PX4: about 0
  contact_margin_m: 0.05
  crash_speed_m_s: 3.0
  crash_tilt_deg: 60.0
