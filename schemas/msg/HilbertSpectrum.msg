# One time column of a Hilbert spectrum (processor decompose.memd): the instantaneous
# amplitude of every IMF and channel added into the bin of its instantaneous frequency.
std_msgs/Header header
float64[] bin_hz          # F bin centres, Hz
float64[] amplitude       # F, rad (log10 of it when log is true)
bool log
