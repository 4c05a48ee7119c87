"""Fly an external autopilot (PX4 SITL/SIH, a bench autopilot, or our own SITL standing in): the camera
rendered from its MAVLink pose (``python -m sitl.camera serve``), the companion unchanged, this ground
station on the GCS link to take off, position, command the landing and score it from telemetry."""
