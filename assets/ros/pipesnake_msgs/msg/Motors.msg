# Per servo (index: the joint, as in /joint_states): the torque the motor applies (N.m) and
# whether it reports a hardware error (Hardware Error Status, the alert bit).
std_msgs/Header header
float64[] torque_nm
bool[] hardware_error
uint32 in_error
