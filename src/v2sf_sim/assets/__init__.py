"""The fish's simulation asset, stage by stage: body profiles from the two views (``profiles``),
the lofted body mesh (``mesh``), the box-bone skeleton (``skeleton``), the MuJoCo model
(``mjcf``) and the asset files (``export``). See docs/assets.md."""
