# One gait event of one foot, seen by one detector.
std_msgs/Header header              # stamp = the instant of the event, on the log's clock
string foot                         # left | right
string event                        # heel_strike | toe_off
string source                       # detector: insole | foot_imu | markers | ...
float32 confidence                  # 0..1
