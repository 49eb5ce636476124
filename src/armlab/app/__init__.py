"""The application layer: the command line (and, later, the GUI), in user units."""
