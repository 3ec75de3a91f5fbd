"""One trial's stages: the view (render, noise), the plan, the IK, the protocol's control
sequence and the outcome read from the checkpoints."""
