"""The ground station: launcher, landing campaigns, logs, reports, and the perception tools."""
