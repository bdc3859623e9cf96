"""Behaviour extraction from video: segmentation and midlines (work in progress, see docs/architecture.md)."""
