"""v2sf_sim."""
