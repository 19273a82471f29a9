"""``interseg config show [--config X] [--set TABLE.KEY=VALUE ...]``: the effective pipeline
configuration (the TOML with the overrides applied) as TOML, and its hash."""

from __future__ import annotations

import typer

from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, user_errors

config_app = typer.Typer(help="Show the effective pipeline configuration.", no_args_is_help=True)


@config_app.command("show")
@user_errors
def show_cmd(config: ConfigOption = None, sets: SetOption = None) -> None:
    """Print the effective configuration as TOML; the first line is a comment with its hash."""
    pipe = pipeline_config(config, sets)
    typer.echo(f"# pipeline hash {pipe.hash()}")
    typer.echo(pipe.to_toml(), nl=False)


def register(app: typer.Typer) -> None:
    app.add_typer(config_app, name="config")
