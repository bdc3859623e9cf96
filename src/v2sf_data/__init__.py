"""v2sf_data."""
