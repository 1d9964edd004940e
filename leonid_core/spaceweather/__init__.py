"""Space weather: observed history, MSFC forecasts, the solar forecast, climatology, scoring."""
