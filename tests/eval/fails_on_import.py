"""A planner module whose own code fails as it is imported (its model needs a GPU)."""

raise RuntimeError("CUDA driver version is insufficient for CUDA runtime version")
