"""Simulation: MuJoCo scenes and verification trials (imports planning, geometry and the root)."""
