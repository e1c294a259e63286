name: ci
on: [push, pull_request]
jobs:
  test:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      # The CPU build of torch: on this runner constraints.txt's pin is resolved
      # against PyTorch's CPU index instead of the default CUDA wheels.
      - name: Install torch (CPU)
        run: |
          python -m venv .venv
          .venv/bin/pip install -c constraints.txt torch --index-url https://download.pytorch.org/whl/cpu
      - name: Lint
        run: make lint
      - name: Test
        run: make test

  # Every dependency at its declared floor (constraints-min.txt pins each one), on the oldest
  # supported Python: a floor in pyproject.toml that is too low fails here.
  test-min:
    runs-on: ubuntu-latest
    env:
      WANDB_MODE: disabled
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.10"
      - name: Install the minimum versions
        run: |
          python -m venv .venv
          .venv/bin/pip install -c constraints-min.txt torch --index-url https://download.pytorch.org/whl/cpu
          .venv/bin/pip install -c constraints-min.txt -e '.[dev]'
          .venv/bin/pip list
      - name: Test
        run: .venv/bin/python -m pytest -q
