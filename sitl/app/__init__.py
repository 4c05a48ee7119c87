"""The SITL process: config, the sim loop (physics, autopilot, telemetry, truth), sim control and the
lockstep gate over Zenoh, the camera worker and its renderer child process, and a test harness."""
