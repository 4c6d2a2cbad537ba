"""The ``cli-help`` directive: the ``--help`` text of ``dobc-control``, generated at build time.

``.. cli-help::`` prints the top-level help, ``.. cli-help:: demo`` that of a sub-command. The
text comes from the command's own argparse parser (``dobc_control.cli._parser``), formatted at
a width of 88 columns, so the page cannot drift from the command.
"""

from __future__ import annotations

import os
from unittest import mock

from docutils import nodes
from docutils.parsers.rst import Directive

WIDTH = 74


def help_text(command: str | None = None) -> str:
    """The help that ``dobc-control [command] --help`` prints."""
    from dobc_control.cli import _parser

    with mock.patch.dict(os.environ, {"COLUMNS": str(WIDTH)}):
        parser = _parser()
        if command is None:
            return parser.format_help()
        for action in parser._subparsers._group_actions:
            if command in action.choices:
                return action.choices[command].format_help()
    raise ValueError(f"dobc-control has no sub-command {command!r}")


class CliHelp(Directive):
    optional_arguments = 1

    def run(self):
        command = self.arguments[0] if self.arguments else None
        prefix = "dobc-control" + (f" {command}" if command else "")
        text = f"$ {prefix} --help\n{help_text(command).rstrip()}"
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


def setup(app):
    app.add_directive("cli-help", CliHelp)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
