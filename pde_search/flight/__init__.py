"""Plan -> fly (stage 3 of the core): the autopilot flight model, the mission builder,
ground-station files and the MAVLink upload."""
