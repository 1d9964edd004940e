"""Leonid's Prefect deployment definitions (prefect.yaml), shipped with the package for `leonid serve`."""
