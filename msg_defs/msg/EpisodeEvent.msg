# An event of the sim bridge: reset, watchdog_brake, watchdog_release,
# joint_limit, rejected_command.
std_msgs/Header header
string event
string task
int64 seed
string detail
