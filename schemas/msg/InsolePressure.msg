# Plantar pressure from one instrumented insole.
# header.stamp is the insole's own clock in a raw log, the shared clock after sync.
std_msgs/Header header
string[] cell_names     # e.g. heel_l, heel_r, arch, met1, met3, met5, hallux, toes
float32[] pressures     # kPa, one per cell, same order as cell_names
