"""The GUI of a tab: persistent shell, per-lesson panels and what they are built from."""
