# One link-pipe contact, in the world frame: the point (m), the normal from the pipe into
# the link, and the normal force (N).
geometry_msgs/Point point
geometry_msgs/Vector3 normal
float64 force_n
