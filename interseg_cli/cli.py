"""The ``interseg`` command: a thin typer app assembling one module per command.

Each module in :mod:`interseg_cli.commands` exposes ``register(app)``. Library errors
(:class:`~interseg_cli.errors.InterSegError`) and usage errors become one ``error: ...`` line and
exit code 2 here (:class:`InterSegGroup`), and nowhere else. ``-h`` is ``--help``; shell
completion is installable (``--install-completion``).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import typer
from typer import _click
from typer.core import TyperArgument, TyperGroup, TyperOption

from interseg_cli import __version__
from interseg_cli.errors import InterSegError

COMMAND_MODULES: tuple[str, ...] = (
    "inspect",
    "segment",
    "drive_robot",
    "sim_node",
    "extract_features",
    "label",
    "train_maxent",
    "demonstrate",
    "replay_online",
    "evaluate",
    "config",
)


# commands whose work runs BLAS on one thread anyway (static perception: see
# perception.pipeline.one_blas_thread), so OpenBLAS need not start its threads (~30 ms)
ONE_BLAS_THREAD: frozenset[str] = frozenset({"segment"})


class _Argument(TyperArgument):
    """A positional argument shown the usual way in the usage line: NAME, [NAME], NAME..."""

    def _usage_display_name(self) -> str:
        name = self.display_name_raw if self.required else f"[{self.display_name_raw}]"
        return name + ("..." if self.nargs != 1 else "")


_VALUE_NAMES = {
    "path": "PATH",
    "int": "INTEGER",
    "float": "FLOAT",
    "str": "TEXT",
    "list[str]": "TEXT",
    "list[path]": "PATH",
}


def _literal(text: str) -> str:
    """Help text shown as written: square brackets ("[sim] table", "label[,episode]") are
    escaped for rich's markup (an already escaped ``\\[`` is kept as one escape)."""
    if "[" not in text:
        return text  # nothing to escape: rich stays unimported
    import rich.markup

    return rich.markup.escape(text.replace("\\[", "["))


# values whose conversion pydantic (typer's coercion) gives as int(text) / float(text)
_INT_TEXT = re.compile(r"-?(?:0|[1-9][0-9]{0,17})")
_FLOAT_TEXT = re.compile(r"-?(?:0|[1-9][0-9]{0,17})(?:\.[0-9]{1,17})?")


def _plain_value(kind: Any, value: Any) -> tuple[bool, Any]:
    """``(True, converted)`` when ``value`` is one whose conversion to ``kind`` (str, bool, int,
    float, Path) is certain and equal to typer's through pydantic; ``(False, None)`` otherwise."""
    if kind is str or kind is bool:
        return type(value) is kind, value
    if kind is int:
        if type(value) is int:
            return True, value
        if type(value) is str and _INT_TEXT.fullmatch(value):
            return True, int(value)
    elif kind is float:
        if type(value) is float:
            return True, value
        if type(value) is int and abs(value) < 2**53:  # an int default: exactly a float
            return True, float(value)
        if type(value) is str and _FLOAT_TEXT.fullmatch(value):
            return True, float(value)
    elif kind is Path:
        if isinstance(value, Path):
            return True, value
        # a path written as Path prints it (the checks' messages quote the text as typed)
        if type(value) is str and value and "\x00" not in value and os.fspath(Path(value)) == value:
            return True, Path(value)
    return False, None


try:  # typer's coercion layer (0.2x): every value through a pydantic TypeAdapter
    from typer._coercion import RuntimeParam, build_runtime_param
    from typer._param_types import coerce_cli_path

    _TYPER_COERCION = True
except ImportError:  # another typer: its own coercion
    RuntimeParam = object  # type: ignore[assignment, misc]
    _TYPER_COERCION = False


@dataclasses.dataclass(frozen=True)
class _PlainRuntimeParam(RuntimeParam):
    """typer's coercion of a str/bool/int/float/Path value (or a list of them) without pydantic
    where the result is certain (:func:`_plain_value`), typer's adapter otherwise."""

    descriptor: Any
    kind: Any
    is_list: bool

    def _coerce_value(self, value: Any, param: Any, ctx: _click.Context) -> Any:
        many = isinstance(value, (list, tuple))
        items = list(value) if self.is_list and many else [value]
        out = []
        for item in items:
            ok, item = _plain_value(self.kind, item)
            if not ok:  # typer's adapter: its value, or its error message
                return build_runtime_param(self.descriptor)._coerce_value(value, param=param, ctx=ctx)
            if self.kind is Path:  # typer's existence and access checks, messages and all
                item = coerce_cli_path(item, self.parameter_info, path_type=Path, param=param, ctx=ctx)
            out.append(item)
        return out if self.is_list else out[0]


def _plain_coercion(param: _click.Parameter) -> None:
    """Give ``param`` a coercion of its values that needs no pydantic (~100 ms to import) when
    its type is str, bool, int, float or Path, or a list of one, with no parser, range or path type.

    typer 0.29 converts every value through a pydantic TypeAdapter (pydantic loads with the
    first value). Values whose conversion is certain (decimal text to int/float, path text to
    Path, a str as it is; a Path then takes typer's own existence and access checks) are
    converted directly; any other value, so every rejected one, goes through typer's adapter as
    before: same values, same error messages."""
    if not _TYPER_COERCION or getattr(param, "_runtime_param", False) is not None:
        return
    desc = getattr(param, "type_descriptor", None)
    if desc is None:
        return
    info = desc.parameter_info
    kind, is_list = desc.annotation, False
    if getattr(kind, "__origin__", None) is list and len(kind.__args__) == 1:
        kind, is_list = kind.__args__[0], True
    if (
        kind in (str, bool, int, float, Path)
        and desc.validation_annotation == desc.annotation
        and desc.file_annotation is None
        and getattr(info, "parser", None) is None
        and getattr(info, "min", None) is None
        and getattr(info, "max", None) is None
        and getattr(info, "path_type", None) in (None, Path)
    ):
        try:
            plain = _PlainRuntimeParam(
                parameter_info=info, annotation=desc.annotation, descriptor=desc, kind=kind, is_list=is_list
            )
        except TypeError:  # a typer whose coercion layer has other fields: leave it its own
            return
        param._runtime_param = plain  # type: ignore[attr-defined]


def _tidy(command: _click.Command) -> None:
    """Help conventions of every command: help text literal (no rich markup), flags show no value placeholder, valued options show
    an upper-case value name (PATH, INTEGER...), arguments their upper-case name."""
    if command.help:
        command.help = _literal(command.help)
    for param in command.params:
        _plain_coercion(param)
        if getattr(param, "help", None):
            param.help = _literal(param.help)  # type: ignore[attr-defined]
        if isinstance(param, TyperArgument) and param.metavar is None:
            param.metavar = (param.name or "ARG").upper()
            param.__class__ = _Argument
        elif isinstance(param, TyperOption) and param.metavar is None:
            if param.is_flag or param.count:
                param.metavar = ""
            else:
                label = param.display_type(_click.Context(command)).strip("<>")
                param.metavar = _VALUE_NAMES.get(label, label.upper())


class InterSegGroup(TyperGroup):
    """The interseg command group: every error a user can cause ends as one ``error: ...`` line.

    Usage errors (a missing option, a value of the wrong type, an unknown command) print as
    ``error: <message> (see '<command> -h')`` with click's exit code 2 instead of a usage
    panel; an :class:`InterSegError` that escapes a command prints as ``error: <message>`` with
    exit 2. Subcommands get the help conventions of :func:`_tidy`."""

    def get_command(self, ctx: _click.Context, cmd_name: str) -> _click.Command | None:
        command = super().get_command(ctx, cmd_name)
        if command is not None and not getattr(command, "_interseg_tidy", False):
            _tidy(command)
            help_option = command.get_help_option(ctx)
            if help_option is not None:
                help_option.metavar = ""
                _plain_coercion(help_option)
            if isinstance(command, TyperGroup) and not isinstance(command, InterSegGroup):
                command.__class__ = InterSegGroup
            command._interseg_tidy = True  # type: ignore[attr-defined]
        return command

    def get_params(self, ctx: _click.Context) -> list[_click.Parameter]:
        if not getattr(self, "_interseg_tidy", False):
            _tidy(self)
            self._interseg_tidy = True
        return super().get_params(ctx)

    def get_help_option(self, ctx: _click.Context) -> Any:
        option = super().get_help_option(ctx)
        if option is not None:
            option.metavar = ""
            _plain_coercion(option)
        return option

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        windows_expand_args: bool = True,
        **extra: Any,
    ) -> Any:
        run = super().main
        if not standalone_mode:
            return run(args, prog_name, complete_var, False, windows_expand_args, **extra)
        try:
            rv = run(args, prog_name, complete_var, False, windows_expand_args, **extra)
        except _click.exceptions.UsageError as err:
            where = f" (see '{err.ctx.command_path} -h')" if err.ctx is not None else ""
            typer.echo(f"error: {err.format_message()}{where}", err=True)
            sys.exit(2)
        except _click.exceptions.ClickException as err:
            typer.echo(f"error: {err.format_message()}", err=True)
            sys.exit(2)
        except typer.Abort:
            typer.echo("aborted", err=True)
            sys.exit(130)
        except InterSegError as err:
            typer.echo(f"error: {err}", err=True)
            sys.exit(2)
        sys.exit(rv if isinstance(rv, int) else 0)


def make_app(commands: Sequence[str] = COMMAND_MODULES) -> typer.Typer:
    """The interseg typer app with the given command modules registered (all by default)."""
    app = typer.Typer(
        name="interseg",
        cls=InterSegGroup,
        help="Interactive segmentation of cluttered piles: recordings -> features -> weights -> robot.",
        no_args_is_help=True,
        context_settings={"help_option_names": ["-h", "--help"]},
        pretty_exceptions_enable=False,
    )
    app.callback()(_root)
    for name in commands:
        importlib.import_module(f"interseg_cli.commands.{name}").register(app)
    return app


def _version(value: bool) -> None:
    if value:
        typer.echo(f"interseg {__version__}")
        raise typer.Exit()


def _root(
    version: bool = typer.Option(
        False, "--version", "-V", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """interseg: segment a pile of unknown objects by interacting with it."""


def _app_for(argv: Sequence[str]) -> typer.Typer:
    """The app a command line needs: only the invoked command's module when the first argument
    names one (so `interseg segment` does not import the learning, robot and ROS stacks of the
    other commands), every command otherwise (help, version, completion, a typo)."""
    name = argv[0].replace("-", "_") if argv else ""
    if name in COMMAND_MODULES and "_INTERSEG_COMPLETE" not in os.environ:
        if name in ONE_BLAS_THREAD:  # before numpy loads OpenBLAS: no thread pool to start
            fresh = "numpy" not in sys.modules
            if os.environ.setdefault("OPENBLAS_NUM_THREADS", "1") == "1" and fresh:
                # numpy's OpenBLAS loads with one thread: perception has nothing to limit
                from interseg_cli.perception.pipeline import blas_loaded_single_threaded

                blas_loaded_single_threaded()
        return make_app((name,))
    return make_app()


_app: typer.Typer | None = None


def __getattr__(name: str) -> Any:
    """``app``: the app with every command, built on first use."""
    global _app
    if name == "app":
        if _app is None:
            _app = make_app()
        return _app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main() -> None:
    """Console entry point: run the app, mapping InterSegError to ``error: ...`` and exit 2.

    Where typer converts a value through pydantic (one :func:`_plain_coercion` leaves to it),
    pydantic's plugin discovery would scan every installed package's entry points (~30 ms);
    interseg uses no pydantic plugin, so the scan is off unless ``PYDANTIC_DISABLE_PLUGINS`` says
    otherwise."""
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    app = _app_for(sys.argv[1:])
    try:
        app(standalone_mode=True)
    except InterSegError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
