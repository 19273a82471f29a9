# One executed movement primitive of the interactive segmentation loop.
# header.stamp: start of the primitive; header.frame_id: the robot base frame.
std_msgs/Header header
builtin_interfaces/Time end_stamp
# grasp, push_forward, pull_backward, push_left, push_right
string primitive
geometry_msgs/Point target
float64 push_distance
# expert, random, heuristic, maxent, maxent-fg, human, ...
string policy
uint32 episode
uint32 step
# the policy's action probabilities, in the order of `primitives` (empty if the policy has none)
string[] primitives
float64[] probabilities
# -1 unknown, 0 bad, 1 good
int8 label
# false when the primitive could not be executed (unreachable, collision on approach)
bool success
# ground-truth object id of the target (simulation only, 0 = unknown)
uint32 target_object
string message
