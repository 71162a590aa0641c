# One frame of optical motion-capture markers (or joint centres from forward kinematics).
std_msgs/Header header
string[] names          # marker labels
float64[] positions     # m, x y z per marker, flattened (3 * len(names)); NaN where not visible
bool[] visible          # false while a marker is occluded
