"""``python -m smartbeam``: the ``smartbeam`` command (:func:`smartbeam.cli.run`)."""

from .cli import run

if __name__ == "__main__":
    run()
