"""Robot-specific conventions mapped onto the generic layers (one module per robot)."""
