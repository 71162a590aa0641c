# A multivariate EMD of joint-angle channels at one frame (processor decompose.memd).
# M IMFs (IMF 1 = highest frequency) x N channels, row-major; residue = the trend.
# Sum over the M IMFs + residue = the input angles at this frame (resampled to the grid).
std_msgs/Header header
string[] name             # the N input channels (joints)
uint32 imfs               # M
float64[] imf             # M x N, rad
float64[] amplitude       # M x N, instantaneous amplitude, rad
float64[] frequency       # M x N, instantaneous frequency, Hz
float64[] residue         # N, rad
