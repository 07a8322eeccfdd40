"""Scene description for rendering with spherical lights: TOML scene files
(:mod:`derive.scene.schema`, reference in ``scenes/schema.md``) and the
packaged example scenes in ``scenes/``."""
