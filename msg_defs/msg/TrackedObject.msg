# Output of the THOR tracker for one camera frame.
std_msgs/Header header
# Axis-aligned box in pixels: x, y of the top-left corner, width, height.
float64[4] box
float32 score
# False when the score fell below the lost-track threshold: the track is
# lost, and box and position are not estimates and must not be used.
bool tracking
# Which memory produced the box: "stm", "ltm" or "base".
string memory
uint32 stm_size
uint32 ltm_size
# Determinant of the long-term memory's Gram matrix and the STM diversity.
float64 gram_determinant
float64 gamma
# Box centre back-projected onto the table plane, in the world frame (m).
geometry_msgs/Point position
bool position_valid
