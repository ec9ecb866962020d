"""Studies and figures built on the model and the planner; they read no bag."""
