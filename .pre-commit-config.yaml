# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install` runs the
# same lint as CI before every commit, with the project's pinned ruff (scripts/lint).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (scripts/lint)
        entry: ./scripts/lint
        language: system
        pass_filenames: false
        types: [python]
