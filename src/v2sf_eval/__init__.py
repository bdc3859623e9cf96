"""v2sf_eval."""
