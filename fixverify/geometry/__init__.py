"""Geometry: mesh intake, surface sampling, wrench space, convex decomposition (imports the root only)."""
