"""Orbit dynamics: atmosphere density, orbit averaging, the mean-element propagator."""
