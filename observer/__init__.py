"""The fixed-time disturbance observer (17)-(19)."""
