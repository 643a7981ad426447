"""Cross-checks against other engines (MuJoCo); their dependencies are imported lazily."""
