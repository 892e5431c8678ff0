"""The capsule as a rigid body in water, and the truth fields it feels."""
