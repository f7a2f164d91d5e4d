"""Options shared by every subcommand, defined once, and the error-to-exit-code mapping."""
from __future__ import annotations

import dataclasses
import functools
import json
import sys
from pathlib import Path
from typing import Any, Callable

import click

from panelflutter_cli.errors import FlutterError

EXIT_OK, EXIT_NUMERICAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


@dataclasses.dataclass(frozen=True)
class Run:
    """What the shared options resolve to, handed to every subcommand as its first argument.

    Attributes
    ----------
    case : Case
        The validated case (overrides applied).
    case_path : Path
    cache_dir : Path or None
        Created cache directory; None with ``--no-cache``.
    no_cache : bool
    json : bool
        Emit one JSON object on stdout (human output and logs go to stderr).
    """

    case: Any
    case_path: Path
    cache_dir: Path | None
    no_cache: bool
    json: bool

    def emit(self, payload: dict, text: str) -> None:
        """Print ``payload`` as JSON on stdout with ``--json``, else ``text`` on stdout."""
        if self.json:
            click.echo(json.dumps(payload, default=_jsonable))
        else:
            click.echo(text)

    def progress(self, message: str) -> None:
        """One plain progress line on stderr."""
        click.echo(message, err=True)


def _jsonable(obj):
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def handle_errors(func: Callable) -> Callable:
    """Map FlutterError subclasses to their exit code and KeyboardInterrupt to 130, no traceback."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        ctx = click.get_current_context()
        try:
            return func(*args, **kwargs)
        except FlutterError as exc:
            click.echo(f"error: {exc}", err=True)
            if ctx.params.get("json_out"):
                click.echo(json.dumps({"error": str(exc), "exit_code": exc.exit_code}))
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)

    return wrapper


def case_options(func: Callable) -> Callable:
    """Add CASE, --set, --json, --cache-dir, --no-cache; load the case; call ``func(run, **rest)``."""

    @click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
    @click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                  help="Override a case value, e.g. --set mesh.nx=8 (value parsed as YAML; repeatable).")
    @click.option("--json", "json_out", is_flag=True,
                  help="Print one JSON object on stdout; progress and logs go to stderr.")
    @click.option("--cache-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
                  help="Artifact cache directory [default: $FLUTTER_CACHE_DIR or ./.flutter-cache].")
    @click.option("--no-cache", is_flag=True, help="Neither read nor write cached artifacts.")
    @functools.wraps(func)
    @handle_errors
    def wrapper(case_path, overrides, json_out, cache_dir, no_cache, **kwargs):
        from panelflutter_cli.cache import cache_dir as resolve_cache_dir
        from panelflutter_cli.config import load_case

        case = load_case(case_path, list(overrides))
        cdir = None if no_cache else resolve_cache_dir(cache_dir)
        run = Run(case=case, case_path=case_path, cache_dir=cdir, no_cache=no_cache, json=json_out)
        return func(run, **kwargs)

    return wrapper


def stdout_is_tty() -> bool:
    """True when stdout is an interactive terminal."""
    return sys.stdout.isatty()
