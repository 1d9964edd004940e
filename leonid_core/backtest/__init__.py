"""The backtest: truth, object set-up, dispersion, scoring and reports."""
