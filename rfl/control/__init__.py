"""The controller side: its own models of the robot, computed from joint angles alone."""
