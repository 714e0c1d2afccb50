//! ROS 2 (to come).
