"""The ``graspgen`` command: LightningCLI ``fit/validate/test/predict`` and the tools (``tools.py``)."""
