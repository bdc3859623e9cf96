"""Behaviour extraction from video: top-view tracking, midlines, quality codes, 30 Hz behaviour (docs/extraction.md)."""
