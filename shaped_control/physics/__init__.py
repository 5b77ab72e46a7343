"""Physics engines as plants: a MuJoCo model stepped, read and checked, with no ROS import."""
