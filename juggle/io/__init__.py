"""Reading and writing files: mocap takes, track tables."""
