# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install` once, then every
# `git commit` runs these. The hooks are local: they call the project's own venv (`make install` first),
# so ruff and mypy are the versions the project is tested with and read their settings from pyproject.toml.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        # the files of [tool.mypy] in pyproject.toml, as `make type` checks them, not just the staged ones
        entry: .venv/bin/mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
