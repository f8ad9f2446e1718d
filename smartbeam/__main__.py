"""``python -m smartbeam``: the ``smartbeam`` command (:func:`smartbeam.cli.main`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
