"""The fish's simulation asset, stage by stage: body profiles from the two views (``profiles``),
the lofted body mesh (``mesh``). See docs/assets.md."""
