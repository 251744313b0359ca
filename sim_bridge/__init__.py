"""The simulated Panda: robot model and limits, MuJoCo scenes, and the sim-bridge node."""
