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
      - name: Test
        run: make test
