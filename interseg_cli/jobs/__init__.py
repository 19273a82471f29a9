"""interseg_cli.jobs: the application layer, one module per verb over config objects:
``drive`` (the online loop live on a robot), ``replay`` (the online loop over a recording),
``study`` (every policy on the same simulated scenes). The Typer commands call these."""
