"""The robot: arm dynamics with disturbance, the sensor with both event triggers, the servo."""
