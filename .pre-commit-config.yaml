# What .ci/run checks, before each commit: ruff, ruff format, mypy --strict and the quick
# test loop (the tests not marked slow). Local hooks, so they run the versions installed
# with `pip install -e ".[dev]"` (the ones CI installs), not copies pinned here.
#   pip install -e ".[dev]" && pre-commit install
#   pre-commit run --all-files        # the same checks by hand
# CI (.ci/run) runs these and then the whole suite, slow tests included.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check .
        language: system
        pass_filenames: false
        types_or: [python, pyi, toml]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check .
        language: system
        pass_filenames: false
        types_or: [python, pyi]
      - id: mypy
        name: mypy (strict, src)
        entry: mypy
        language: system
        pass_filenames: false
        types_or: [python, pyi, toml]
      - id: quick-tests
        name: pytest -m "not slow and not network" -n auto (the quick loop)
        entry: python -m pytest -q -m "not slow and not network" -n auto
        language: system
        pass_filenames: false
        always_run: true
