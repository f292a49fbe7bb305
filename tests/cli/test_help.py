"""Every ``sac`` subcommand explains itself: a one-line summary, an example that parses, and
every option with a help text that gives its unit; defaults and choices appear in --help."""

import argparse
import os
import shlex
import subprocess
import sys

import pytest

from engine.cli.explain import HelpFormatter
from engine.cli.main import build_parser

UNITS = {"_mm": "mm", "_px": "px", "_s": " s"}


def subcommands():
    parser = build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    summaries = {choice.dest: choice.help for choice in action._choices_actions}
    return parser, [(name, sub, summaries.get(name)) for name, sub in action.choices.items()]


PARSER, COMMANDS = subcommands()


@pytest.mark.parametrize("name,sub,summary", COMMANDS, ids=[c[0] for c in COMMANDS])
def test_subcommand_has_summary_example_and_documented_options(name, sub, summary, monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # no wrapping inside "(default: ...)"
    hint = f"sac {name}: make it with engine.cli.explain.add_command(...)"
    assert sub.formatter_class is HelpFormatter, hint
    assert summary and "\n" not in summary, hint
    assert sub.epilog and sub.epilog.startswith("example:"), hint
    for line in sub.epilog.splitlines()[1:]:
        words = shlex.split(line.strip())
        assert words[:2] == ["sac", name], line
        PARSER.parse_args(words[1:])  # the example is a valid command line
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        what = f"sac {name} {'/'.join(action.option_strings) or action.dest}"
        assert action.help, f"{what} has no help text"
        for suffix, unit in UNITS.items():
            if action.dest.endswith(suffix):
                assert unit in f" {action.help}", f"{what}: the help should say the unit ({unit.strip()})"
    text = " ".join(sub.format_help().split())
    for action in sub._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
            continue
        if action.option_strings and action.default is not None and action.default is not False:
            assert f"(default: {action.default})" in text or "default" in action.help, \
                f"sac {name}: the default of {action.dest} is not shown"
        if action.choices:
            assert all(str(c) in text for c in action.choices), f"sac {name}: choices of {action.dest}"


def test_help_of_a_command_shows_defaults_units_and_the_example():
    out = subprocess.run([sys.executable, "-m", "engine.cli.main", "sweep", "--help"],
                         capture_output=True, text=True, check=True,
                         env={**os.environ, "COLUMNS": "200"}).stdout
    assert "(default: pseudo-random)" in out and "example:\n  sac sweep" in out
    assert "--tile-px" in out and "px" in out
