"""The MuJoCo simulation: scene, simulated motion capture, scripted partner, lockstep session."""
