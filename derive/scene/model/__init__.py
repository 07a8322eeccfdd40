"""The scene model: the TOML table reader (:mod:`.tables`), Phong materials (:mod:`.materials`), the receivers,
each reading its own table (:mod:`.receivers`), and scene files validated into frozen dataclasses
(:mod:`.schema`; the packaged scenes and ``schema.md`` in ``scenes/``)."""
