# Ground truth from the simulator: which objects touch, which were removed, where they are.
std_msgs/Header header
# instance ids as in /sim/ground_truth/instances (0 = none)
uint32[] object_ids
# flattened touching pairs (a0, b0, a1, b1, ...), a < b
uint32[] pairs
# ids grasped out of the scene
uint32[] removed
# one pose per object id, in header.frame_id
geometry_msgs/Pose[] poses
