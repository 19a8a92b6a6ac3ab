"""The ``flexarm`` command line (Typer + Rich).

Every command that prints a table also takes ``--json`` and then prints the same
content as JSON on stdout (numbers as numbers, units named).

One module a group of commands, each adding its commands with ``register(app)``; they share
:mod:`flexarm.cli.common` and never import each other, and each imports what its command
needs (numba, matplotlib, Dask, the studies) only when the command runs.
"""

from __future__ import annotations

import typer

from flexarm.cli import animate, batch, linearize, reproduce, run

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Model, simulate and control flexible robots.")
for _commands in (run, reproduce, batch, linearize, animate):
    _commands.register(app)
