"""Procedural MuJoCo scenes built with ``mujoco.MjSpec``: arm, grippers, camera, objects."""
