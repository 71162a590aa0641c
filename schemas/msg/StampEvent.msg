# A foot stamp seen by one device, used to put every device on one clock.
std_msgs/Header header              # stamp = shared session time of the event
string device                       # device that saw it
builtin_interfaces/Time device_time # the event in that device's own clock
uint32 stamp_index                  # index of the physical stamp, matched across devices
float32 confidence                  # 0..1
