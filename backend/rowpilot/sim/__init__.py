"""The embedded simulator: the platform, its sensors and a field, run on simulated time."""
