"""The UR5 with the magnet on its flange: kinematics, IK, joint servo, J_FA."""
