# pre-commit install  (the tools come from the dev extra: pip install -e ".[dev]"; local hooks, no network)
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: pyright
        name: pyright
        entry: pyright -p pyproject.toml
        language: system
        types_or: [python, pyi]
        pass_filenames: false
