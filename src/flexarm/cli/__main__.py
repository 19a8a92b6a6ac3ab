"""``python -m flexarm.cli``: the ``flexarm`` command."""

from flexarm.cli import main

main()
