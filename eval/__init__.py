"""Evaluation: rendering, IK, trial protocol, backends, results and the ``graspeval`` CLI."""
