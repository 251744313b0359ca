# Joint torque command for the 7 arm joints, without gravity compensation
# (the robot side adds g(q), as libfranka expects).
std_msgs/Header header
# Monotonic counter of the sender; lockstep consumers use it to detect gaps.
uint64 seq
# Joint torques, N m, in joint order panda_joint1..7.
float64[] effort
