"""Label modes of ``interseg label``: ground truth, observed reward, a person's CSV.

Every mode produces candidate labels (N,) in {-1, 0, 1} and merges them into the table's
``label`` column: existing labels (0/1) are kept unless ``overwrite``; rows a mode cannot label
keep what they had. The interactive mode lives in :mod:`interseg_cli.learning.interactive`.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from interseg_cli.groundtruth.outcome import ActionOutcome, is_good_action
from interseg_cli.learning.config import LabelsConfig
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.table import column, set_labels, with_labels

HISTORY_KEY = b"interseg.label_history"
GOOD_WORDS = {"1": 1, "good": 1, "true": 1, "yes": 1, "0": 0, "bad": 0, "false": 0, "no": 0}


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def ground_truth_labels(table: pa.Table) -> np.ndarray:
    """:func:`~interseg_cli.groundtruth.outcome.is_good_action` of each row's ``gt_*`` columns:
    1 good, 0 bad, -1 where the row has no ground truth (real recordings)."""
    pb, pa_ = column(table, "gt_pairs_before"), column(table, "gt_pairs_after")
    sb, sa = column(table, "gt_singulated_before"), column(table, "gt_singulated_after")
    rem = column(table, "gt_removed")
    spb, spa = column(table, "gt_scene_pairs_before"), column(table, "gt_scene_pairs_after")
    tdb, tda = column(table, "gt_target_degree_before"), column(table, "gt_target_degree_after")
    gr, grd, fal = (
        column(table, "gt_grasped", 0),
        column(table, "gt_grasped_degree_before", 0),
        column(table, "gt_fallen", 0),
    )
    out = np.full(table.num_rows, -1, dtype=np.int8)
    for i in range(table.num_rows):
        good = is_good_action(
            ActionOutcome(
                pairs_before=_opt_int(pb[i]),
                pairs_after=_opt_int(pa_[i]),
                singulated_before=_opt_int(sb[i]),
                singulated_after=_opt_int(sa[i]),
                removed=bool(rem[i]),
                scene_pairs_before=_opt_int(spb[i]),
                scene_pairs_after=_opt_int(spa[i]),
                target_degree_before=_opt_int(tdb[i]),
                target_degree_after=_opt_int(tda[i]),
                grasped=int(gr[i]),
                grasped_degree_before=int(grd[i]),
                fallen=int(fal[i]),
            )
        )
        if good is not None:
            out[i] = 1 if good else 0
    return out


def _opt_int(v: Any) -> int | None:
    return None if v is None else int(v)


def reward_labels(table: pa.Table, cfg: LabelsConfig | None = None) -> np.ndarray:
    """Good (1) when the spectral norm of the target's graph fell by >= ``min_relative_drop``
    (relative) or, with ``split_is_good``, the scene gained clusters; bad (0) otherwise; -1 when
    neither the norms nor the cluster counts are known."""
    cfg = cfg or LabelsConfig()
    snb, sna = column(table, "spectral_norm_before"), column(table, "spectral_norm_after")
    cb, ca = column(table, "clusters_before"), column(table, "clusters_after")
    out = np.full(table.num_rows, -1, dtype=np.int8)
    for i in range(table.num_rows):
        b, a = _num(snb[i]), _num(sna[i])
        known = False
        good = False
        if math.isfinite(b) and math.isfinite(a) and b > 0:
            known = True
            good = (b - a) / b >= cfg.min_relative_drop
        if cb[i] is not None and ca[i] is not None:
            known = True
            good = good or (cfg.split_is_good and int(ca[i]) > int(cb[i]))
        if known:
            out[i] = 1 if good else 0
    return out


def merge_labels(
    table: pa.Table,
    new: np.ndarray,
    source: str,
    *,
    overwrite: bool = False,
    note: dict[str, Any] | None = None,
) -> pa.Table:
    """Write ``new`` labels (N,) into the table where they are defined (0/1): always on unlabelled
    rows, on labelled rows only with ``overwrite``."""
    table = with_labels(table)
    labels = np.array(column(table, "label", -1), dtype=np.int8)
    sources = [str(s) for s in column(table, "label_source", "")]
    new = np.asarray(new, dtype=np.int8)
    for i in np.flatnonzero(new >= 0):
        if labels[i] < 0 or overwrite:
            labels[i], sources[i] = new[i], source
    return note_history(
        set_labels(table, labels, sources), {"source": source, "overwrite": overwrite, **(note or {})}
    )


def note_history(table: pa.Table, entry: dict[str, Any]) -> pa.Table:
    """Append ``entry`` to the ``interseg.label_history`` metadata (JSON list): which modes (and
    thresholds) produced the labels."""
    meta = dict(table.schema.metadata or {})
    try:
        hist = json.loads(meta.get(HISTORY_KEY, b"[]"))
    except ValueError:
        hist = []
    hist.append(entry)
    meta[HISTORY_KEY] = json.dumps(hist).encode()
    return table.replace_schema_metadata(meta)


def label_from_ground_truth(table: pa.Table, *, overwrite: bool = False) -> pa.Table:
    """Label from the simulator's ground-truth columns (see :func:`ground_truth_labels`)."""
    return merge_labels(table, ground_truth_labels(table), "ground-truth", overwrite=overwrite)


def label_from_reward(
    table: pa.Table,
    cfg: LabelsConfig | None = None,
    *,
    threshold: float | None = None,
    overwrite: bool = False,
) -> pa.Table:
    """Label from the observed change of the scene graph (see :func:`reward_labels`);
    ``threshold`` overrides ``cfg.min_relative_drop``."""
    cfg = cfg or LabelsConfig()
    if threshold is not None:
        cfg = dataclasses.replace(cfg, min_relative_drop=float(threshold))
    return merge_labels(
        table,
        reward_labels(table, cfg),
        "reward",
        overwrite=overwrite,
        note={"config": dataclasses.asdict(cfg or LabelsConfig())},
    )


def _parse_label(text: str, where: str) -> int:
    key = text.strip().lower()
    if key not in GOOD_WORDS:
        raise LearningError(f"{where}: label {text!r} is not one of 1/0/good/bad")
    return GOOD_WORDS[key]


def label_from_csv(
    table: pa.Table, csv_path: str | Path, *, overwrite: bool = False
) -> tuple[pa.Table, list[dict[str, Any]]]:
    """Join a person's CSV (header ``recording,step,label`` [+ ``episode``]) onto the table.

    Recordings match exactly or by file name. Returns the table and the CSV rows that matched no
    table row (each with its line number)."""
    path = Path(csv_path)
    if not path.is_file():
        raise LearningError(f"{path}: label CSV does not exist")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
            header = [h.strip() for h in (rows[0].keys() if rows else [])]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise LearningError(f"{path}: cannot read CSV ({err})") from err
    if not rows:
        raise LearningError(f"{path}: label CSV has no rows (header recording,step,label)")
    missing = [c for c in ("recording", "step", "label") if c not in header]
    if missing:
        raise LearningError(f"{path}: CSV lacks column(s) {', '.join(missing)} (has {', '.join(header)})")
    recs = [str(r) for r in column(table, "recording", "")]
    eps = [int(e) for e in column(table, "episode", 0)]
    steps = [int(s) for s in column(table, "step", -1)]
    exact: dict[tuple[str, int], list[int]] = {}
    by_name: dict[tuple[str, int], list[int]] = {}
    for i, (r, s) in enumerate(zip(recs, steps)):
        exact.setdefault((r, s), []).append(i)
        by_name.setdefault((os.path.basename(r), s), []).append(i)
    new = np.full(table.num_rows, -1, dtype=np.int8)
    unmatched: list[dict[str, Any]] = []
    for line, row in enumerate(rows, start=2):
        row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
        where = f"{path}:{line}"
        try:
            step = int(row["step"])
        except ValueError:
            raise LearningError(f"{where}: step {row['step']!r} is not an integer") from None
        value = _parse_label(row["label"], where)
        cand = exact.get((row["recording"], step)) or by_name.get(
            (os.path.basename(row["recording"]), step), []
        )
        if row.get("episode"):
            try:
                ep = int(row["episode"])
            except ValueError:
                raise LearningError(f"{where}: episode {row['episode']!r} is not an integer") from None
            cand = [i for i in cand if eps[i] == ep]
        if not cand:
            unmatched.append({"line": line, **row})
            continue
        for i in cand:
            if new[i] >= 0 and new[i] != value:
                raise LearningError(
                    f"{where}: contradicts an earlier CSV line for {row['recording']} step {step}"
                )
            new[i] = value
    return merge_labels(table, new, "csv", overwrite=overwrite, note={"csv": str(path)}), unmatched


def agreement(labels: np.ndarray, reference: np.ndarray) -> dict[str, Any]:
    """Agreement of ``labels`` with ``reference`` where both are 0/1: share equal, Cohen's kappa,
    confusion counts (``good_good`` = both good, ``good_bad`` = label good, reference bad, ...)."""
    a, r = np.asarray(labels), np.asarray(reference)
    m = (a >= 0) & (r >= 0)
    n = int(m.sum())
    if n == 0:
        return {"rows": 0, "agreement": None, "kappa": None}
    a, r = a[m], r[m]
    po = float(np.mean(a == r))
    pe = float(np.mean(a == 1) * np.mean(r == 1) + np.mean(a == 0) * np.mean(r == 0))
    kappa = (po - pe) / (1 - pe) if pe < 1 else 1.0
    return {
        "rows": n,
        "agreement": po,
        "kappa": kappa,
        "good_good": int(((a == 1) & (r == 1)).sum()),
        "good_bad": int(((a == 1) & (r == 0)).sum()),
        "bad_good": int(((a == 0) & (r == 1)).sum()),
        "bad_bad": int(((a == 0) & (r == 0)).sum()),
    }


@dataclass(frozen=True)
class LabelSummary:
    """What one labelling call did: ``labelled`` rows it set, ``kept`` rows labelled before,
    ``unlabelled`` rows left at -1, and the good/bad totals after."""

    labelled: int
    kept: int
    unlabelled: int
    good: int
    bad: int


def summarize(before: pa.Table, after: pa.Table) -> LabelSummary:
    """Compare the label columns of a table before and after a labelling call."""
    before = with_labels(before)
    lb = np.array(column(before, "label", -1), dtype=np.int8)
    sb = [str(s) for s in column(before, "label_source", "")]
    la = np.array(column(after, "label", -1), dtype=np.int8)
    sa = [str(s) for s in column(after, "label_source", "")]
    changed = int(sum(1 for i in range(la.size) if la[i] >= 0 and (la[i] != lb[i] or sa[i] != sb[i])))
    kept = int(sum(1 for i in range(la.size) if lb[i] >= 0 and la[i] == lb[i] and sa[i] == sb[i]))
    return LabelSummary(
        labelled=changed,
        kept=kept,
        unlabelled=int((la < 0).sum()),
        good=int((la == 1).sum()),
        bad=int((la == 0).sum()),
    )
