"""The arm with the magnet on its flange (any serial arm from a URDF): kinematics, IK, joint
servo, J_FA, the arm registry and the base's placement."""
