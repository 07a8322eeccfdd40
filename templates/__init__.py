"""The Jinja templates of every backend, a resource package: installed as derive.templates (see pyproject.toml)."""
