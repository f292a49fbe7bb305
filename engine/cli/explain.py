"""Subcommands that explain themselves: a one-line summary, an example, every option's default.

Every ``sac`` subcommand is made with :func:`add_command`::

    p = add_command(subparsers, "demo", summary="run the whole loop on the simulated bench",
                    example="sac demo --scene soldier --out out/demo")
    p.add_argument("--trials", type=int, default=None, help="trials (default: the scene's recipe)")

``--help`` then prints the summary, the options with ``(default: ...)`` appended where the help
does not already give one, the choices, and the example at the end. Options that carry a unit
say it in their help (the option names already end in ``_mm``, ``_px``, ``_s``); a test walks
every subcommand and checks all of this.
"""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's and example's line breaks; appends each option's default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "%(default)" in text or "default" in text.lower():
            return text
        if action.default is None or action.default is False or action.default == argparse.SUPPRESS \
                or not action.option_strings:
            return text
        if isinstance(action, (argparse._StoreTrueAction, argparse._HelpAction,
                               argparse._VersionAction)):
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"


def add_command(subparsers, name: str, *, summary: str, example: str | list[str],
                details: str | None = None) -> argparse.ArgumentParser:
    """Add subcommand ``name``: ``summary`` in ``sac --help``, ``example`` under its own help.

    Parameters
    ----------
    subparsers : the ``add_subparsers()`` action of the ``sac`` parser.
    name : the subcommand.
    summary : one line, lower case, no full stop (shown in ``sac --help`` and atop ``--help``).
    example : one command line (or several) a user can paste, starting with ``sac``.
    details : optional paragraph(s) shown under the summary.
    """
    examples = [example] if isinstance(example, str) else list(example)
    description = summary[:1].upper() + summary[1:] + "." + (f"\n\n{details}" if details else "")
    epilog = "example:\n" + "\n".join(f"  {line}" for line in examples)
    return subparsers.add_parser(name, help=summary, description=description, epilog=epilog,
                                 formatter_class=HelpFormatter)


def record_outputs(args: argparse.Namespace, folder) -> None:
    """Write ``folder/made-by.json`` (``engine.sidecar``): this command line, its parameters
    and what each file of the folder holds. Call it after the folder's files are written."""
    from engine.sidecar import write_sidecar

    parameters = {k: v for k, v in vars(args).items() if k not in ("func", "command_line", "command")}
    write_sidecar(folder, command=getattr(args, "command_line", "sac"), parameters=parameters)


def add_quiet_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--quiet`` flag of every command that shows progress."""
    parser.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def add_format_argument(parser: argparse.ArgumentParser) -> None:
    """``--format tiff|ome-zarr``: how a result's float images are written (docs/files.md)."""
    parser.add_argument("--format", default="tiff", choices=("tiff", "ome-zarr"),
                        help="float images as one TIFF each, or as one OME-Zarr store "
                             "images.ome.zarr (y, x in mm); the PNGs are written either way")
