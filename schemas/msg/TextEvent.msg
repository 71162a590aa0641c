# A text event from a device: an LSL string marker, an annotation, a trigger label.
std_msgs/Header header              # stamp = the device's clock in a raw log
string source                       # the stream or device that sent it
string text                         # the event text (several channels joined by tabs)
