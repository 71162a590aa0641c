# Gait state of the walking subject: simulator truth or a processor's estimate.
std_msgs/Header header
float32 phase                       # 0..1, 0 = right toe-off, 1 = next right toe-off
float32 speed                       # m/s, mean walking speed of the current stride
geometry_msgs/Vector3 pelvis_velocity   # m/s, world frame (x forward along the walk, z up)
geometry_msgs/Point pelvis_position     # m, world frame
float32 heading                     # rad, walking direction about +z
bool left_stance
bool right_stance
bool walking                        # false while standing, stamping or turning
