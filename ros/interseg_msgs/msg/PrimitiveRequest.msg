# A movement primitive for the robot's executor node to run (interseg -> robot).
# header.stamp: stamp of the observation the decision was made on; header.frame_id: the frame of
# `target` (the robot base frame).
std_msgs/Header header
# unique per request within a run; the PrimitiveResult answering it carries the same id
uint32 id
# grasp, push_forward, pull_backward, push_left, push_right
string primitive
geometry_msgs/Point target
