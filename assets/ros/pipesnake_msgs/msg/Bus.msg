# The Dynamixel bus's counters since the start (robot, mirror). rate_hz: cycles per second
# so far (NaN before the first second).
std_msgs/Header header
uint64 cycles
uint64 failed_cycles
uint64 bytes_out
uint64 bytes_in
float64 rate_hz
