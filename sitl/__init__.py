"""The simulator process: GUAM Lift+Cruise vehicle (JAX), PX4-like autopilot on MAVLink, camera over Zenoh."""
