# An event of the sim bridge: reset, watchdog_brake, watchdog_release,
# joint_limit, rejected_command, obstacle_collision (obstacle scene: a contact
# of the arm with an obstacle begins).
std_msgs/Header header
string event
string task
int64 seed
string detail
