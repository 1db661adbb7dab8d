"""``python -m trajopt.cli``: the ``trajopt`` command."""

from . import entry

entry()
