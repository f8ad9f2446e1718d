"""``python -m smartbeam``: the ``smartbeam`` command (:func:`smartbeam.cli.main`)."""

import sys

from .cli import main

sys.exit(main())
