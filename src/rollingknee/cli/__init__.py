"""The command line: ``rollingknee <command> ...`` (``main.py``; plotting and animation in
``viz.py``)."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
