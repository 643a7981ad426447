"""Robot description: parametric URDF generation, loading with loop closures, kinematics."""
