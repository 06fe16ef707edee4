"""Lab hardware: the WAM over CAN, OptiTrack NatNet."""
