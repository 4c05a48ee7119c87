# SITL process config (sitl/app/config.py documents every field, its unit and bounds).
# Ports left null follow the instance N: MAVLink peers 14540+N / 14550+N, Zenoh listen 7447+N.
instance: 0
truth_rate_hz: 20.0
mavlink:
  bind_host: 127.0.0.1
  peer_host: 127.0.0.1
  offboard_port: null
  gcs_port: null
  mav_type: 20
  gcs_signing_key_file: null
  rates_hz:
    LOCAL_POSITION_NED: 30.0
    GLOBAL_POSITION_INT: 30.0
    ATTITUDE: 30.0
    ATTITUDE_QUATERNION: 30.0
    EXTENDED_SYS_STATE: 5.0
    SYS_STATUS: 5.0
    GPS_RAW_INT: 5.0
    ALTITUDE: 10.0
    BATTERY_STATUS: 1.0
    DISTANCE_SENSOR: 10.0
    HOME_POSITION: 0.5
zenoh:
  port: null
  listen_host: 127.0.0.1
clock:
  mode: realtime
  ack_timeout_s: 2.0
  physics_steps_per_tick: 1
home:
  lat_deg: 37.4125
  lon_deg: -121.999
  alt_amsl_m: 10.0
scenario:
  start_ned_m: null
  yaw_deg: 0.0
  condition: day
  seed: 0
  camera: true
params:
  COM_OF_LOSS_T: 1.0
  COM_OBL_RC_ACT: 0
  MIS_TAKEOFF_ALT: 10.0
