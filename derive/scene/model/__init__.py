"""The scene model: the typed table reader (:mod:`.tables`, on msgspec), the domain rules
(:mod:`.rules`), Phong materials (:mod:`.materials`), the receivers, each declaring and reading its
own table (:mod:`.receivers`), scene files validated into frozen dataclasses (:mod:`.schema`; the
packaged scenes and ``schema.md`` in ``scenes/``), and the reference's tables of keys rendered
from the declared tables (:mod:`.reference`)."""
