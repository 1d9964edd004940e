"""Element sets: TLE / OMM parsing, validation and tidy tables."""
