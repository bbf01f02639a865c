"""The 3-D view of a tab: lesson ``Scene`` data drawn as viser scene nodes (no GUI)."""
