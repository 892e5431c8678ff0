"""What the operator or an experiment asks of the system: maneuvers and presets."""
