# Camera server for an external autopilot (python -m sitl.camera serve; sitl/camera/serve.py documents
# every field, its unit and bounds). Ports left null follow the instance N: Zenoh listens on 7447+N.
pose_from: "udpin:0.0.0.0:14550"   # the autopilot's ground-station stream (PX4 SITL sends here)
instance: 0
zenoh_port: null
zenoh_host: 127.0.0.1
sysid: null                        # follow the first autopilot seen
condition: day
seed: 0
camera_config: null
world_config: null
pad_offset_ned_m: [0.0, 0.0, 0.0]  # the pad at the autopilot's local origin (home)
stale_after_s: 0.5
max_pose_skew_s: 0.2
truth_rate_hz: 20.0
