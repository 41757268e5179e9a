"""The ``dedsctl`` command line: a click group whose commands live in sibling modules.

The CLI is thin: each command parses options, calls the rooms of the house
(spec, synthesis, control, backends, learning) and prints.  Every
:class:`~dedsctl.errors.UserError` becomes one line ``file:line:col: message`` on
stderr and exit code 2 -- never a traceback.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from typing import NoReturn

import click

from dedsctl import __version__
from dedsctl.errors import Note, UserError, one_line

# Sibling modules that each add their commands to ``main``; a missing one is skipped
# so that the synthesis commands work in an install without the simulator extras.
_COMMAND_MODULES = ("synthesis", "simulate", "learn", "verify", "curriculum")


class _Group(click.Group):
    """A click group that turns user errors -- ours and click's usage errors -- into one line, exit code 2."""

    def make_context(self, info_name, args, parent=None, **extra):  # type: ignore[no-untyped-def, override]
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except click.exceptions.NoArgsIsHelpError:
            raise
        except click.ClickException as err:
            _usage_error(err)

    def invoke(self, ctx: click.Context):  # type: ignore[override]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", Note)
                warnings.showwarning = _show_note(warnings.showwarning)
                return super().invoke(ctx)
        except UserError as err:
            click.echo(f"dedsctl: {err}" if err.position is None else str(err), err=True)
            sys.exit(UserError.exit_code)
        except click.exceptions.NoArgsIsHelpError:
            raise
        except click.ClickException as err:
            _usage_error(err)
        except RecursionError:
            click.echo("dedsctl: the input is nested too deeply to process", err=True)
            sys.exit(UserError.exit_code)


def _show_note(previous):  # type: ignore[no-untyped-def]
    """A ``warnings.showwarning`` that prints a :class:`Note` as its one line,
    and other warnings as before."""

    def show(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
        if issubclass(category, Note):
            click.echo(str(message), err=True)
        else:
            previous(message, category, filename, lineno, file, line)

    return show


def _usage_error(err: click.ClickException) -> NoReturn:
    """click's four-line usage message as one line: ``dedsctl: … (see 'dedsctl CMD --help')``."""
    ctx = err.ctx if isinstance(err, click.UsageError) else None
    hint = f" (see '{ctx.command_path} --help')" if ctx is not None and ctx.command_path else ""
    message = " ".join(err.format_message().split())
    click.echo(one_line(f"dedsctl: {message}{hint}"), err=True)
    sys.exit(UserError.exit_code)


#: the exit status of a command whose trials ran but some failed (their rows hold the errors)
TRIALS_FAILED = 1


def exit_if_failed(errors: list[str | None], record: object) -> None:
    """Exit with :data:`TRIALS_FAILED` when any trial failed, after everything was written and printed.

    Why: a script that runs ``--trials`` (or a test) must not read a set with a failed trial as a
    success; the failures stay rows of ``record``, with the other trials' results beside them.
    """
    failed = sum(e is not None for e in errors)
    if failed:
        click.echo(f"dedsctl: {failed} of {len(errors)} trials failed (their errors: {record})", err=True)
        sys.exit(TRIALS_FAILED)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dedsctl")
def main() -> None:
    """Specify, verify and learn robot behaviour on a control basis."""


for _name in _COMMAND_MODULES:
    try:
        importlib.import_module(f"dedsctl.cli.{_name}")
    except ModuleNotFoundError as _err:  # only tolerate the module itself being absent
        if _err.name != f"dedsctl.cli.{_name}":
            raise
