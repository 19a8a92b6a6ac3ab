"""Controllers, one module per family. See :class:`flexarm.control.base.Controller`."""

from flexarm.control.base import Controller

__all__ = ["Controller"]
