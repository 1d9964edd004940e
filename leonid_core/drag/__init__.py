"""Ballistic coefficient C_B = Cd*A/m from TLE histories: estimation and filtering."""
