# One policy decision, published at the policy rate (60 Hz).
std_msgs/Header header
# Name of the action space the action is expressed in (JT, JP, JV, CP, CV,
# OI_JP, MI_JP, ..., RMP). The controller rejects an action whose space is not
# the one it runs.
string action_space
# Normalized action in [-1, 1] (dimension fixed by the action space).
float64[] data
# Monotonic counter of the policy node, to detect drops.
uint64 seq
