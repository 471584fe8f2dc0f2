# `pip install pre-commit && pre-commit install`: the same checks CI runs (`make check`), before each commit.
# Both hooks use the project's virtualenv (`make install-test` creates it), so the versions are pyproject.toml's.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (pycodestyle, pyflakes, import order)
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (pde_search, app, worker)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types: [python]
