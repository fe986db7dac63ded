"""G-code: a reader with modal state, arc fitting, posts (GRBL, LinuxCNC) and a GRBL-like planner."""
