"""Reports: pictures, plots and HTML pages (imports sim, planning, geometry and the root)."""
