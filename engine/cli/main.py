"""Entry point of the ``sac`` command.

Each subcommand lives in its own module under ``engine.cli`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable taking the
parsed arguments and returning an exit code. A ``SacError`` becomes one line on stderr and
exit code 2; no traceback reaches the user.
"""

from __future__ import annotations

import argparse
import importlib
import re
import shlex
import sys

from engine.errors import SacError

# Modules that define subcommands; a missing module is skipped so the CLI keeps working while
# parts of the engine are still being written.
COMMANDS = [
    "engine.cli.resources_cmd",
    "engine.cli.simulate_cmd",
    "engine.cli.patterns_cmd",
    "engine.cli.demo_cmd",
    "engine.cli.calibrate_cmd",
    "engine.cli.acquire_cmd",
    "engine.cli.plan_cmd",
    "engine.cli.reconstruct_cmd",
    "engine.cli.sweep_cmd",
    "engine.cli.reprocess_cmd",
    "engine.cli.live_cmd",
    "engine.cli.refocus_cmd",
    "engine.cli.screens_cmd",
    "engine.cli.bench_cmd",
]


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # A value that starts like a negative number is a value, not an option: Python 3.11's
        # matcher takes only plain numbers, so "--depths -30:30:3" failed with "expected one
        # argument" (sac has no option that looks like a number; Python 3.13 matches this way)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message):  # argparse's own errors: one line (no usage dump), exit 2
        print(f"sac: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from engine import __version__
    from engine.cli.explain import HelpFormatter

    parser = _Parser(prog="sac", formatter_class=HelpFormatter,
                     description="Synthetic aperture confocal imaging (Levoy et al. 2004): "
                                 "calibrate, acquire, reconstruct, sweep,\n"
                                 "on a simulated bench "
                                 "or real devices.",
                     epilog="Run 'sac COMMAND --help' for a command's options and an example.")
    parser.add_argument("--version", action="version", version=f"sac {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module_name in COMMANDS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:  # the command modules load numpy, OpenCV...: Ctrl-C there is no traceback either
        parser = build_parser()
    except KeyboardInterrupt:
        print("sac: interrupted", file=sys.stderr)
        return 130
    words = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(words)
    except SystemExit as exc:  # --help (0) or an option refused by argparse (2)
        return exc.code if isinstance(exc.code, int) else 2
    args.command_line = shlex.join(["sac", *words])  # for the output folders' made-by.json
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from engine.cli.progress import close_open_lines

    previous = _terminate_like_interrupt()
    try:
        return int(args.func(args) or 0)
    except SacError as exc:
        close_open_lines()
        print(f"sac: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file problem no check foresaw: still one line, exit 2
        close_open_lines()
        where = f" {exc.filename!r}" if exc.filename else ""
        print(f"sac: error: cannot use{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        close_open_lines()
        # run_to_end puts how to continue into the interrupt's message
        print(f"sac: {exc.args[0] if exc.args else 'interrupted'}", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            import signal

            signal.signal(signal.SIGTERM, previous)


def _terminate_like_interrupt():
    """SIGTERM (``kill``, a closed terminal's session manager, a batch system's time limit)
    unwinds like Ctrl-C, so every command's cleanup runs (a folder made before the first frame
    removed, advice on how to continue) instead of the process vanishing mid-write."""
    import signal
    import threading

    def interrupt(signum, frame):
        raise KeyboardInterrupt("terminated")

    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGTERM, interrupt)  # the previous handler, put back after
    except (ValueError, OSError):
        return None


if __name__ == "__main__":
    sys.exit(main())
