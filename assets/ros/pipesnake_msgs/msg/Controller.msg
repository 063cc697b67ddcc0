# The hybrid controller of Wang & Kamegawa 2022 (Eq. 1-9; Figures 7-10), one array per
# quantity, indexed by joint as in /joint_states. SI. NaN where this side runs no controller
# (a mirror only reads the servos).
std_msgs/Header header
string controller
float64 r
float64[] nominal_angle
float64[] goal_angle
float64[] actual_angle
float64[] nominal_torque
float64[] goal_torque
float64[] input_torque
float64[] external_torque
