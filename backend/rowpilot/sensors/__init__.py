"""Sensor interfaces and their simulations: GNSS (RTK, two antennas), camera."""
