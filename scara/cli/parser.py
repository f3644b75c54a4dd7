"""The ``scara`` command line's parser: one subcommand per module of :data:`COMMANDS`, each
adding its own options and examples, with one-line usage errors and each option's default
shown in its help."""

from __future__ import annotations

import argparse
from typing import NoReturn

from scara.cli import campaign, cycle, identify, info, replay, study
from scara.cli.common import EXIT_ERROR, _one_line
from scara.core.version import __version__

#: the commands, in the order of ``scara --help``: each module's NAME, HELP, EXAMPLES,
#: add_parser(command) and run(args)
COMMANDS = (info, study, campaign, identify, cycle, replay)
EXAMPLES = {c.NAME: c.EXAMPLES for c in COMMANDS}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``scara study: error: argument --jobs: ...``."""

    def error(self, message: str) -> NoReturn:
        hint = "" if message.startswith("argument ") else f" (see '{self.prog} --help')"
        self.exit(EXIT_ERROR, f"{self.prog}: error: {_one_line(message)}{hint}\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Examples kept as written; each option's default shown unless its help says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if (
            "default" in text
            or d is None
            or d is False
            or d is argparse.SUPPRESS
            or action.nargs == 0
            or not action.option_strings
        ):
            return text
        return f"{text} (default: %(default)s)"


def _common() -> argparse.ArgumentParser:
    """-v/--verbose and -q/--quiet, shared by every command."""
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_argument_group("messages")
    group.add_argument("-v", "--verbose", action="store_true",
                       help="diagnostic messages too (logging level DEBUG)")  # fmt: skip
    group.add_argument("-q", "--quiet", action="store_true",
                       help="no progress display and no messages but errors and warnings")  # fmt: skip
    return common


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``scara`` and its commands (:data:`COMMANDS`)."""
    parser = _Parser(
        prog="scara",
        description="Analysis and control of a 4-DOF SCARA arm: the study, Monte-Carlo "
        "campaigns, identification, cycle time and Meshcat replays.",
        epilog="Run 'scara COMMAND --help' for a command's options and examples.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = [_common()]

    def command(name: str, help: str, examples: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                              epilog=examples, formatter_class=_Formatter,
                              parents=common)  # fmt: skip

    for c in COMMANDS:
        c.add_parser(command)
    return parser
