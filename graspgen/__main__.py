"""``python -m graspgen``: the ``graspgen`` console script."""

import sys

from graspgen.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
