"""The command line's one error type and its one-line argparse."""

from __future__ import annotations

import argparse


class UsageError(ValueError):
    """A bad command line: reported as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse, but an error is one line (the usage of ``train`` is 60 lines long)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")

    def _get_values(self, action, arg_strings):
        # Python 3.11's argparse drops the value of ``--seeds=--`` and stores [] without
        # its type or choices check (a traceback later): take "--" as the value it is
        if action.option_strings and arg_strings == ["--"]:
            value = self._get_value(action, "--")
            self._check_value(action, value)
            return value if action.nargs in (None, argparse.OPTIONAL) else [value]
        return super()._get_values(action, arg_strings)
