"""The application layer: the command line and the browser GUI, in user units (mm, degrees)."""
