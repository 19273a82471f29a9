# The outcome of a PrimitiveRequest (robot -> interseg), published once the motion has settled.
# header.stamp: when the result was published; header.frame_id: the robot base frame.
std_msgs/Header header
# the id of the PrimitiveRequest this answers
uint32 id
# false when the primitive could not be executed (unreachable, collision on approach); the scene
# is then unchanged
bool success
# sensor time of the motion: frames stamped in (start_stamp, end_stamp) are tracked through it,
# the first frame stamped at or after end_stamp is the settled view
builtin_interfaces/Time start_stamp
builtin_interfaces/Time end_stamp
string message
