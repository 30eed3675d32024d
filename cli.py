"""Run the arsmc command line from a checkout: ``python cli.py simulate``."""

import sys

from arsmc.cli import main

if __name__ == "__main__":
    sys.exit(main())
