"""Tasks: the key points a motion must pass (the paper's gate path)."""
