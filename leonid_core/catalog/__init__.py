"""Catalogues of objects: SATCAT filters and DISCOS mass/area."""
