# derived from /work/main/configs/sitl.yaml by the ground station: {'clock.ack_timeout_s': 10.0, 'clock.physics_steps_per_tick': 5, 'mavlink.rates_hz.LOCAL_POSITION_NED': 5.0, 'mavlink.rates_hz.GLOBAL_POSITION_INT': 5.0, 'mavlink.rates_hz.ATTITUDE': 5.0, 'mavlink.rates_hz.ATTITUDE_QUATERNION': 5.0, 'mavlink.rates_hz.DISTANCE_SENSOR': 5.0, 'mavlink.rates_hz.EXTENDED_SYS_STATE': 2.0, 'mavlink.rates_hz.SYS_STATUS': 2.0, 'mavlink.rates_hz.GPS_RAW_INT': 2.0, 'mavlink.rates_hz.ALTITUDE': 2.0, 'camera_config': '/work/main/experiments/paper4/baseline/day/campaign_day/configs/worker0_camera.yaml'}
camera_config: /work/main/experiments/paper4/baseline/day/campaign_day/configs/worker0_camera.yaml
clock:
  ack_timeout_s: 10.0
  mode: realtime
  physics_steps_per_tick: 5
home:
  alt_amsl_m: 10.0
  lat_deg: 37.4125
  lon_deg: -121.999
instance: 0
mavlink:
  bind_host: 127.0.0.1
  gcs_port: null
  gcs_signing_key_file: null
  mav_type: 20
  offboard_port: null
  peer_host: 127.0.0.1
  rates_hz:
    ALTITUDE: 2.0
    ATTITUDE: 5.0
    ATTITUDE_QUATERNION: 5.0
    BATTERY_STATUS: 1.0
    DISTANCE_SENSOR: 5.0
    EXTENDED_SYS_STATE: 2.0
    GLOBAL_POSITION_INT: 5.0
    GPS_RAW_INT: 2.0
    HOME_POSITION: 0.5
    LOCAL_POSITION_NED: 5.0
    SYS_STATUS: 2.0
params:
  COM_OBL_RC_ACT: 0
  COM_OF_LOSS_T: 1.0
  MIS_TAKEOFF_ALT: 10.0
scenario:
  camera: true
  condition: day
  seed: 0
  start_ned_m: null
  yaw_deg: 0.0
truth_rate_hz: 20.0
zenoh:
  listen_host: 127.0.0.1
  port: null
