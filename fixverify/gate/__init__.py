"""The CI gate: baselines, JUnit (imports everything below it)."""
