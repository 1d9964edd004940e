"""Operational products for flying objects: lifetime forecasts."""
