# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install`, then these run on every
# commit with the tools of the test extra (pip install -e '.[test]'), the same versions CI uses (.ci/run).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format --check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (model, analysis, control, simulate)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
