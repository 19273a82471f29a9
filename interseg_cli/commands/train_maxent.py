"""``interseg train-maxent LABELED.parquet --out WEIGHTS.json [--lambda X | --cv K]``: learn one
weight vector per primitive (L1 max-ent by L-BFGS, or a linear SVM baseline)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, table_console, user_errors
from interseg_cli.outputs import check_outputs
from interseg_cli.seeds import check_seed

if TYPE_CHECKING:
    from interseg_cli.learning.weights import Weights


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def summary_rows(weights: Weights) -> list[dict[str, Any]]:
    """One dict per primitive: examples, positives, nnz, status, held-out metrics."""
    rows = []
    for a in weights.primitives:
        t = weights.training["per_primitive"][a]
        h = weights.heldout["per_primitive"][a]
        rows.append(
            {
                "primitive": a,
                "examples": t["examples"],
                "positives": t["positives"],
                "nonzero": t["nnz"],
                "status": t["status"],
                "accuracy": h["accuracy"],
                "auc": h["auc"],
                "log_loss": h["log_loss"],
                "folds": h["folds"],
            }
        )
    return rows


@user_errors
def train_cmd(
    labeled: Annotated[Path, typer.Argument(help="Labelled Parquet table (interseg label).")],
    out: Annotated[Path, typer.Option("--out", help="Weights JSON to write.")],
    lam: Annotated[
        Optional[float],
        typer.Option("--lambda", help="L1 weight lambda (svm: C = 1/lambda). Default: \\[learning] lam."),
    ] = None,
    cv: Annotated[
        Optional[int], typer.Option("--cv", help="Choose lambda by K-fold cross-validation.")
    ] = None,
    learner: Annotated[str, typer.Option("--learner", help="maxent | svm")] = "maxent",
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the folds.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON summary instead.")] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
) -> None:
    """Fit the per-primitive weights and print examples, positives, non-zeros, held-out metrics."""
    from rich.table import Table

    from interseg_cli.jobs.train import train_weights_file

    check_seed(seed)
    check_outputs(inputs={"LABELED": labeled, "--config": config}, files={"--out": out})
    weights = train_weights_file(
        labeled, out, pipeline_config(config, sets), lam=lam, cv=cv, learner=learner, seed=seed
    )
    rows = summary_rows(weights)
    pol = weights.heldout.get("policy", {})
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "weights": str(out),
                    "learner": learner,
                    "lambda": weights.lam,
                    "heldout_method": weights.heldout["method"],
                    "policy_heldout_auc": pol.get("auc"),
                    "cv": weights.training.get("cv"),
                    "primitives": rows,
                },
                default=lambda x: None,
            )
        )
        return
    t = Table(title=f"{learner} weights, lambda={weights.lam:.4g}")
    for c in ("primitive", "examples", "positives", "nonzero", "accuracy", "auc", "log_loss", "status"):
        t.add_column(c, justify="left" if c in ("primitive", "status") else "right", no_wrap=True)
    for r in rows:
        t.add_row(
            *(
                _fmt(r[c])
                for c in (
                    "primitive",
                    "examples",
                    "positives",
                    "nonzero",
                    "accuracy",
                    "auc",
                    "log_loss",
                    "status",
                )
            )
        )
    table_console().print(t)
    typer.echo(f"weights written to {out}")
    typer.echo(f"held-out: {weights.heldout['method']}")
    skipped = weights.training.get("cv", {}).get("skipped")
    if skipped:
        typer.echo(f"--cv not run: {skipped}")
    fallback = weights.training.get("cv", {}).get("fallback")
    if fallback:
        typer.echo(f"warning: {fallback}", err=True)
    if pol:
        typer.echo(
            f"policy ranking of the executed action, held-out AUC {_fmt(pol.get('auc'))} "
            f"over {pol.get('rows')} rows (0.5 = chance)"
        )


def register(app: typer.Typer) -> None:
    """Add ``train-maxent`` to the interseg app."""
    app.command("train-maxent")(train_cmd)
