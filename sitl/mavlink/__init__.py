"""The autopilot's MAVLink 2 side (pymavlink): links with optional signing, the endpoint (commands,
offboard setpoints, parameters, streams), telemetry builders, and a small ground-station client."""
