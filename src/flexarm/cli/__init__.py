"""The ``flexarm`` command line (Typer + Rich).

Every command that prints a table also takes ``--json`` and then prints the same
content as JSON on stdout (numbers as numbers, units named).

One module a group of commands, each adding its commands with ``register(app)``; they share
:mod:`flexarm.cli.common` and never import each other, and each imports what its command
needs (numba, matplotlib, Dask, the studies) only when the command runs.
"""

from __future__ import annotations

import atexit
import os
import sys

import typer

from flexarm.cli import animate, batch, linearize, reproduce, run

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Model, simulate and control flexible robots.")
for _commands in (run, reproduce, batch, linearize, animate):
    _commands.register(app)


def main() -> None:
    """The ``flexarm`` command: :data:`app`, then a quick exit.

    After the command, the exit handlers run and the output is flushed; then the process
    ends without tearing the interpreter down (freeing every module and numba's compiled
    code costs about 0.3 s of CPU, a fifth of a warm ``flexarm run``). In-process use (the
    tests) calls :data:`app`.
    """
    try:
        app()
        code = 0
    except SystemExit as exc:
        code = exc.code
    if isinstance(code, str):  # sys.exit("message"): printed, status 1, as Python does
        print(code, file=sys.stderr)
        code = 1
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except OSError:  # a closed pipe (| head): what Python's own exit would ignore too
            pass
    os._exit(code or 0)
