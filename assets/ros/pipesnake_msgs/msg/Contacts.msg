# The link-pipe contacts of one physics step (the simulator's; a robot senses none).
std_msgs/Header header
uint32 count
float64 total_force_n
pipesnake_msgs/Contact[] contacts
