"""Kinematics (pinocchio) and trajectories (ruckig) for the UR5."""
