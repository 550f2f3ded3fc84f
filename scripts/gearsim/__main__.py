"""``python -m gearsim``: the ``gear`` command line (:func:`gearsim.cli.console`)."""

from .cli import console

console()
