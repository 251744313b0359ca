# Counters of the sim bridge, published at 10 Hz.
std_msgs/Header header
# "lockstep" or "realtime"; profile "nominal" or "gap".
string mode
string profile
string task
float64 sim_time
uint64 steps
uint64 commands_applied
uint64 commands_rejected
uint64 commands_late
uint64 steps_missed
uint64 watchdog_trips
bool braking
uint64 joint_limit_hits
