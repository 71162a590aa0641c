# A named vector of scalars: generic derived values (and anything without a better type).
std_msgs/Header header
string[] names
float64[] values
