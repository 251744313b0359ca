# State of the 1 kHz action-space controller, published every tick.
std_msgs/Header header
string action_space
# Joint position (rad) and velocity (rad/s) targets after the safety layer.
float64[] q_desired
float64[] qd_desired
# q_desired - q (rad).
float64[] tracking_error
# Commanded torque (N m) after saturation and rate limiting.
float64[] effort
# Expected constraint violation (thesis Eq. 6.5) of the latest policy step:
# any joint velocity, acceleration or jerk limit violated by the targets.
bool ecv
bool velocity_violation
bool acceleration_violation
bool jerk_violation
# Normalized tracking error (thesis Eq. 6.6) of the latest policy step.
float64 nte
bool safety_layer_enabled
# True while the controller holds position because the action is stale.
bool holding
# True while no fresh joint state arrives (no torque is published then).
bool joint_state_stale
uint64 rejected_actions
# Measured period of the last tick and the compute time of the tick (s).
float64 loop_period
float64 compute_time
