"""``python -m nldem COMMAND ...``: the same command line as ``nldem`` (:func:`nldem.cli.main`)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
