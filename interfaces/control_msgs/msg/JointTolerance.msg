# control_msgs/msg/JointTolerance as in ROS 2 Jazzy (control_msgs 5.8.0).
# A joint's tolerance: 0 uses the controller's own, negative means none (no limit).
string name
float64 position
float64 velocity
float64 acceleration
