"""ocp layer."""
