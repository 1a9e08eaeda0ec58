"""The `hyvol` command line (DESIGN.md §8).

Each subcommand lives in ``hyvol/commands/<name>.py`` with ``add_parser(subparsers)`` and
``run(args) -> int``. Errors about the user's input end as one line on stderr and a
non-zero exit, never as a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import HyvolError

COMMANDS = ("info", "build", "render", "bench")
EXIT_INPUT = 2


def _parser(available):
    p = argparse.ArgumentParser(prog="hyvol", description="Fast, exact volume rendering of sparse volumes.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, mod in available.items():
        mod.add_parser(sub)
    return p


def _commands():
    out = {}
    for name in COMMANDS:
        try:
            out[name] = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as e:
            if e.name != f"{__package__}.commands.{name}":
                raise
    return out


def _positive(value, option):
    if value is not None and not value > 0:
        raise HyvolError(f"{option} must be positive, got {value:g}")
    return value


def _bytes(text):
    from .limits import parse_bytes
    return parse_bytes(text) if text is not None else None


def main(argv=None) -> int:
    available = _commands()
    args = _parser(available).parse_args(argv)
    try:
        from . import limits
        with limits.overridden(max_samples=_positive(getattr(args, "max_samples", None), "--max-samples"),
                               max_host_bytes=_bytes(getattr(args, "max_memory", None)),
                               max_device_bytes=_bytes(getattr(args, "max_device_memory", None))):
            return int(available[args.command].run(args) or 0)
    except HyvolError as e:
        print(f"hyvol: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as e:
        where = f": {e.filename}" if getattr(e, "filename", None) else ""
        print(f"hyvol: error: {e.strerror or e}{where}", file=sys.stderr)
        return EXIT_INPUT
    except MemoryError:
        print("hyvol: error: out of host memory", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("hyvol: interrupted", file=sys.stderr)
        return 130
