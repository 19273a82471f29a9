"""Bad input, tried on every command as a careful user would: each case is one row of a table.

Every case must end in exactly one ``error: ...`` line on stderr naming the file or flag, exit code
2, no traceback, no new file in the workspace and every input byte-identical (sha256 before and
after). The cases run in-process through typer's CliRunner on a small workspace: a recording
copied from the fixtures, a synthetic features/labelled table, weights trained on it, a real RGB-D
folder, and files made wrong on purpose.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.learning.labels import label_from_ground_truth
from interseg_cli.learning.synthetic import make_features_table
from interseg_cli.learning.table import with_labels
from interseg_cli.learning.train import train

REPO = Path(__file__).resolve().parent.parent
FIXTURES = REPO / "fixtures" / "bags"
REAL_SCENE = Path(os.environ.get("INTERSEG_SHARED", REPO.parent / "shared")) / "real-rgbd" / "scene_00"


@dataclass(frozen=True)
class Case:
    """One bad invocation: ``argv`` with ``{W}``-style names of workspace files, and the exact
    error line expected (``{ws}`` is the workspace folder)."""

    command: str
    name: str
    argv: tuple[str, ...]
    error: str


def _weights_variant(src: Path, dst: Path, key: str, value: float) -> None:
    doc = json.loads(src.read_text())
    if key in ("mean", "std"):
        doc[key][3] = value
    else:
        doc[key] = [[value] * len(row) for row in doc[key]]
    dst.write_text(json.dumps(doc))  # json writes NaN / Infinity as Python reads them


def build_workspace(root: Path) -> Path:
    """The pristine files every case starts from (copied per case)."""
    ws = root / "ws"
    ws.mkdir()
    shutil.copy(FIXTURES / "sim_labels_random.mcap", ws / "rec.mcap")
    shutil.copy(FIXTURES / "sim_ros1.bag", ws / "ros1.bag")
    table = make_features_table(60, np.random.default_rng(0))
    pq.write_table(table, ws / "F.parquet")
    labelled = label_from_ground_truth(with_labels(table))
    pq.write_table(labelled, ws / "L.parquet")
    train(labelled, lam=0.05).save(ws / "W.json")
    _weights_variant(ws / "W.json", ws / "W_nan_mean.json", "mean", math.nan)
    _weights_variant(ws / "W.json", ws / "W_inf_std.json", "std", math.inf)
    _weights_variant(ws / "W.json", ws / "W_huge.json", "W", 1e300)
    shutil.copytree(REAL_SCENE, ws / "scene")
    scene8 = ws / "scene8"
    shutil.copytree(REAL_SCENE, scene8)
    depth = cv2.imread(str(scene8 / "depth.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(scene8 / "depth.png"), (depth // 16).clip(0, 255).astype(np.uint8))
    cam = json.loads((REAL_SCENE / "camera.json").read_text())
    for name, fx in (("fxneg", -cam["fx"]), ("fxzero", 0.0), ("fxnan", math.nan)):
        d = ws / f"scene_{name}"
        shutil.copytree(REAL_SCENE, d)
        (d / "camera.json").write_text(json.dumps({**cam, "fx": fx}))
    d = ws / "scene_camlist"
    shutil.copytree(REAL_SCENE, d)
    (d / "camera.json").write_text("[1, 2, 3]")
    d = ws / "scene_camlatin1"
    shutil.copytree(REAL_SCENE, d)
    (d / "camera.json").write_bytes(b'{"fx": 1, "note": "\xe9"}')
    from interseg_cli.features.textons import TextonCodebook

    book = TextonCodebook.default().to_dict()
    book["centers"][2][1] = math.nan
    (ws / "tex_nan.json").write_text(json.dumps(book))
    for suffix in (".json", ".mcap", ".parquet", ".rrd"):
        (ws / f"devnull{suffix}").symlink_to("/dev/null")  # a device given as an output file
        (ws / f"outdir{suffix}").mkdir()  # a folder given as an output file
        (ws / f"outdir{suffix}" / "keep.txt").write_text("x\n")
    (ws / "plain.txt").write_text("not a directory\n")
    (ws / "somedir").mkdir()
    (ws / "somedir" / "keep.txt").write_text("x\n")
    (ws / "cfgdir").mkdir()
    (ws / "cfgdir" / "keep.txt").write_text("x\n")
    (ws / "latin1.toml").write_bytes(b"# caf\xe9\n[sim]\nfriction = 0.5\n")
    (ws / "bad.toml").write_text("[sim\nfriction = \n")
    (ws / "labels_latin1.csv").write_bytes(b"recording,step,label\ncaf\xe9.mcap,0,1\n")
    (ws / "labels_nocols.csv").write_text("a,b\n1,2\n")
    return ws


def _cases() -> list[Case]:
    """The table: (command, class of bad input) -> the one line expected."""
    cases: list[Case] = []

    def add(command: str, name: str, argv: str, error: str) -> None:
        cases.append(Case(command, name, tuple(argv.split()), error))

    # -- every command: --config and --set ------------------------------------------------------
    base = {
        "inspect": "inspect {ws}/rec.mcap",
        "segment": "segment {ws}/scene",
        "drive-robot": "drive-robot --max-actions 1",
        "extract-features": "extract-features {ws}/rec.mcap --out {ws}/out.parquet",
        "label": "label {ws}/F.parquet --out {ws}/out.parquet --from-ground-truth",
        "train-maxent": "train-maxent {ws}/L.parquet --out {ws}/out.json",
        "replay-online": "replay-online {ws}/rec.mcap --weights {ws}/W.json",
        "evaluate": "evaluate --episodes 1 --policies static --out {ws}/study",
        "config": "config show",
    }
    for command, argv in base.items():
        add(
            command,
            "config-dir",
            f"{argv} --config {{ws}}/cfgdir",
            "{ws}/cfgdir: config is a directory, not a TOML file",
        )
        add(
            command,
            "config-latin1",
            f"{argv} --config {{ws}}/latin1.toml",
            "{ws}/latin1.toml: config is not UTF-8 text (byte 0xe9 at offset 5)",
        )
        add(
            command,
            "config-missing",
            f"{argv} --config {{ws}}/nope.toml",
            "{ws}/nope.toml: config file does not exist",
        )
        add(
            command,
            "config-bad-toml",
            f"{argv} --config {{ws}}/bad.toml",
            "{ws}/bad.toml: not valid TOML: Expected ']' at the end of a table declaration "
            "(at line 1, column 5)",
        )
        add(
            command,
            "set-unknown-table",
            f"{argv} --set nope.x=1",
            "--set 'nope.x=1': no table [nope]; tables: sync, perception, features, labels, "
            "learning, online, sim, ros2",
        )

    # -- outputs that cannot be written, refused before any work --------------------------------
    outputs = {
        "drive-robot": ("drive-robot --max-actions 1", "--report"),
        "drive-robot-record": ("drive-robot --max-actions 1", "--record"),
        "extract-features": ("extract-features {ws}/rec.mcap", "--out"),
        "extract-features-fit": ("extract-features {ws}/rec.mcap --out {ws}/o.parquet", "--fit-textons"),
        "label": ("label {ws}/F.parquet --from-ground-truth", "--out"),
        "train-maxent": ("train-maxent {ws}/L.parquet", "--out"),
        "replay-online": ("replay-online {ws}/rec.mcap --weights {ws}/W.json", "--report"),
        "segment": ("segment {ws}/scene", "--rrd"),
        "evaluate": ("evaluate --episodes 1 --policies static", "--out"),
    }
    ext = {
        "--report": ".json",
        "--record": ".mcap",
        "--out": ".parquet",
        "--fit-textons": ".json",
        "--rrd": ".rrd",
    }
    for key, (argv, flag) in outputs.items():
        command = key.split("-record")[0].split("-fit")[0]
        e = ext[flag] if command != "train-maxent" else ".json"
        if command == "evaluate":
            add(
                command,
                "out-is-file",
                f"{argv} {flag} {{ws}}/plain.txt",
                f"{flag} {{ws}}/plain.txt: exists and is not a directory",
            )
            add(
                command,
                "out-under-file",
                f"{argv} {flag} {{ws}}/plain.txt/study",
                f"{flag} {{ws}}/plain.txt/study: {{ws}}/plain.txt is not a directory",
            )
            add(
                command,
                "out-proc",
                f"{argv} {flag} /proc/interseg_study",
                f"{flag} /proc/interseg_study: cannot write in /proc (No such file or directory)",
            )
            continue
        add(
            command,
            f"{key}-proc",
            f"{argv} {flag} /proc/interseg_out{e}",
            f"{flag} /proc/interseg_out{e}: cannot write in /proc (No such file or directory)",
        )
        add(
            command,
            f"{key}-under-file",
            f"{argv} {flag} {{ws}}/plain.txt/out{e}",
            f"{flag} {{ws}}/plain.txt/out{e}: {{ws}}/plain.txt is not a directory",
        )
        add(
            command,
            f"{key}-is-dir",
            f"{argv} {flag} {{ws}}/outdir{e}",
            f"{flag} {{ws}}/outdir{e}: is a directory, not a file",
        )
        add(
            command,
            f"{key}-device",
            f"{argv} {flag} {{ws}}/devnull{e}",
            f"{flag} {{ws}}/devnull{e}: exists and is not a regular file",
        )

    # -- an output that is one of the command's own inputs (by resolved path) -------------------
    add(
        "train-maxent",
        "out-is-input",
        "train-maxent {ws}/L.parquet --out {ws}/L.parquet",
        "--out {ws}/L.parquet: is also the input LABELED; choose another path",
    )
    add(
        "train-maxent",
        "out-is-input-relative",
        "train-maxent {ws}/L.parquet --out {ws}/somedir/../L.parquet",
        "--out {ws}/somedir/../L.parquet: is also the input LABELED; choose another path",
    )
    add(
        "label",
        "out-is-input",
        "label {ws}/F.parquet --out {ws}/F.parquet --from-ground-truth",
        "--out {ws}/F.parquet: is also the input FEATURES; choose another path",
    )
    add(
        "label",
        "out-is-csv",
        "label {ws}/F.parquet --out {ws}/labels_nocols.csv --from-csv {ws}/labels_nocols.csv",
        "--out {ws}/labels_nocols.csv: is also the input --from-csv; choose another path",
    )
    add(
        "replay-online",
        "report-is-recording",
        "replay-online {ws}/rec.mcap --weights {ws}/W.json --report {ws}/rec.mcap",
        "--report {ws}/rec.mcap: is also the input RECORDING; choose another path",
    )
    add(
        "replay-online",
        "report-is-weights",
        "replay-online {ws}/rec.mcap --weights {ws}/W.json --report {ws}/W.json",
        "--report {ws}/W.json: is also the input --weights; choose another path",
    )
    add(
        "drive-robot",
        "report-is-record",
        "drive-robot --max-actions 1 --record {ws}/x.mcap --report {ws}/x.mcap",
        "--report {ws}/x.mcap: is also the output --record; choose another path",
    )
    add(
        "drive-robot",
        "report-is-weights",
        "drive-robot --max-actions 1 --policy maxent --weights {ws}/W.json --report {ws}/W.json",
        "--report {ws}/W.json: is also the input --weights; choose another path",
    )
    add(
        "drive-robot",
        "record-dir-is-file",
        "drive-robot --max-actions 1 --record-dir {ws}/plain.txt",
        "--record-dir {ws}/plain.txt: exists and is not a directory",
    )
    add(
        "extract-features",
        "out-is-recording",
        "extract-features {ws}/rec.mcap --out {ws}/rec.mcap",
        "--out {ws}/rec.mcap: is also the input PATHS; choose another path",
    )
    add(
        "extract-features",
        "fit-textons-is-out",
        "extract-features {ws}/rec.mcap --out {ws}/o.parquet --fit-textons {ws}/o.parquet",
        "--fit-textons {ws}/o.parquet: is also the output --out; choose another path",
    )
    add(
        "extract-features",
        "fit-textons-is-textons",
        "extract-features {ws}/rec.mcap --out {ws}/o.parquet --textons {ws}/tex_nan.json "
        "--fit-textons {ws}/tex_nan.json",
        "--fit-textons {ws}/tex_nan.json: is also the input --textons; choose another path",
    )
    add(
        "segment",
        "rrd-is-input",
        "segment {ws}/rec.mcap --rrd {ws}/rec.mcap",
        "--rrd {ws}/rec.mcap: the file name must end in .rrd",
    )

    # -- negative --seed ---------------------------------------------------------------------------
    add("drive-robot", "seed-negative", "drive-robot --max-actions 1 --seed -1", "--seed -1: must be >= 0")
    add(
        "evaluate",
        "seed-negative",
        "evaluate --episodes 1 --policies static --out {ws}/study --seed -1",
        "--seed -1: must be >= 0",
    )
    add(
        "replay-online",
        "seed-negative",
        "replay-online {ws}/rec.mcap --weights {ws}/W.json --seed -1",
        "--seed -1: must be >= 0",
    )
    add(
        "train-maxent",
        "seed-negative",
        "train-maxent {ws}/L.parquet --out {ws}/o.json --seed -3",
        "--seed -3: must be >= 0",
    )

    # -- numbers that are not numbers ------------------------------------------------------------
    for value in ("nan", "inf", "-1"):
        add(
            "train-maxent",
            f"lambda-{value}",
            f"train-maxent {{ws}}/L.parquet --out {{ws}}/o.json --lambda {value}",
            f"--lambda {float(value)}: must be a finite number >= 0",
        )
    add(
        "train-maxent",
        "cv-one",
        "train-maxent {ws}/L.parquet --out {ws}/o.json --cv 1",
        "--cv 1 must be >= 2",
    )
    add(
        "train-maxent",
        "learner-bad",
        "train-maxent {ws}/L.parquet --out {ws}/o.json --learner tree",
        "--learner 'tree' is not one of maxent, svm",
    )
    add(
        "train-maxent",
        "unlabelled",
        "train-maxent {ws}/F.parquet --out {ws}/o.json",
        "{ws}/F.parquet: no 'label' column; run `interseg label` first",
    )
    add(
        "train-maxent",
        "not-parquet",
        "train-maxent {ws}/plain.txt --out {ws}/o.json",
        "{ws}/plain.txt: not a readable Parquet table (Could not open Parquet input source '{ws}/plain.txt': Parquet magic bytes not found in footer. Either the file is corrupted or this is not a parquet file.)",
    )
    add(
        "train-maxent",
        "missing-input",
        "train-maxent {ws}/nope.parquet --out {ws}/o.json",
        "{ws}/nope.parquet: table does not exist",
    )

    # -- weights that are not usable -------------------------------------------------------------
    for variant, what in (("W_nan_mean", "mean"), ("W_inf_std", "std"), ("W_huge", "W")):
        msg = (
            f"{{ws}}/{variant}.json: weights {what} must be finite"
            if what != "W"
            else f"{{ws}}/{variant}.json: weights W has |value| up to 1e+300; scores would overflow "
            "(at most 1e+100)"
        )
        add("replay-online", variant, f"replay-online {{ws}}/rec.mcap --weights {{ws}}/{variant}.json", msg)
        add(
            "drive-robot",
            variant,
            f"drive-robot --max-actions 1 --policy maxent --weights {{ws}}/{variant}.json",
            msg,
        )
        add(
            "evaluate",
            variant,
            f"evaluate --episodes 1 --policies maxent --out {{ws}}/study --weights {{ws}}/{variant}.json",
            msg,
        )
    add(
        "replay-online",
        "weights-missing",
        "replay-online {ws}/rec.mcap --weights {ws}/nope.json",
        "{ws}/nope.json: weights file does not exist",
    )
    add(
        "replay-online",
        "weights-not-json",
        "replay-online {ws}/rec.mcap --weights {ws}/plain.txt",
        "{ws}/plain.txt: not a readable weights JSON (Expecting value: line 1 column 1 (char 0))",
    )
    add(
        "replay-online",
        "recording-missing",
        "replay-online {ws}/nope.mcap --weights {ws}/W.json",
        "{ws}/nope.mcap: recording does not exist",
    )

    # -- perception inputs -------------------------------------------------------------------------
    add(
        "segment",
        "depth-8bit",
        "segment {ws}/scene8",
        "{ws}/scene8/depth.png: 8-bit image; a depth PNG must be 16-bit unsigned (millimetres "
        "times depth_unit_m)",
    )
    for name, shown in (("fxneg", "-612.937"), ("fxzero", "0.0"), ("fxnan", "nan")):
        add(
            "segment",
            name,
            f"segment {{ws}}/scene_{name}",
            f"{{ws}}/scene_{name}/camera.json: fx = {shown} must be a finite number > 0",
        )
    add(
        "segment",
        "camera-json-list",
        "segment {ws}/scene_camlist",
        "{ws}/scene_camlist/camera.json: expected a JSON object with fx, fy, cx, cy",
    )
    add(
        "segment",
        "camera-json-latin1",
        "segment {ws}/scene_camlatin1",
        "{ws}/scene_camlatin1/camera.json: not UTF-8 text",
    )
    add(
        "segment",
        "frame-out-of-range",
        "segment {ws}/scene --frame 3",
        "--frame 3: {ws}/scene is a single RGB-D frame (use --frame 0)",
    )
    add("segment", "missing", "segment {ws}/nope", "{ws}/nope: no such file or folder")
    add(
        "extract-features",
        "textons-nan",
        "extract-features {ws}/rec.mcap --out {ws}/o.parquet --textons {ws}/tex_nan.json",
        "{ws}/tex_nan.json: texton codebook centre 2 is not finite",
    )
    add(
        "extract-features",
        "textons-not-json",
        "extract-features {ws}/rec.mcap --out {ws}/o.parquet --textons {ws}/plain.txt",
        "{ws}/plain.txt: not a texton codebook (unreadable JSON: Expecting value: line 1 column 1 (char 0))",
    )
    add(
        "extract-features",
        "recording-missing",
        "extract-features {ws}/nope.mcap --out {ws}/o.parquet",
        "{ws}/nope.mcap: recording does not exist",
    )
    add(
        "extract-features",
        "out-not-a-table",
        "extract-features {ws}/rec.mcap --out {ws}/L.parquet/x",
        "--out {ws}/L.parquet/x: {ws}/L.parquet is not a directory",
    )

    # -- label -------------------------------------------------------------------------------------
    add(
        "label",
        "no-mode",
        "label {ws}/F.parquet --out {ws}/o.parquet",
        "give exactly one of --from-ground-truth, --from-reward, --from-csv FILE, --interactive (got none)",
    )
    add(
        "label",
        "csv-latin1",
        "label {ws}/F.parquet --out {ws}/o.parquet --from-csv {ws}/labels_latin1.csv",
        "{ws}/labels_latin1.csv: cannot read CSV ('utf-8' codec can't decode byte 0xe9 in position 24: invalid continuation byte)",
    )
    add(
        "label",
        "csv-no-columns",
        "label {ws}/F.parquet --out {ws}/o.parquet --from-csv {ws}/labels_nocols.csv",
        "{ws}/labels_nocols.csv: CSV lacks column(s) recording, step, label (has a, b)",
    )
    add(
        "label",
        "features-missing",
        "label {ws}/nope.parquet --out {ws}/o.parquet --from-ground-truth",
        "{ws}/nope.parquet: table does not exist",
    )

    # -- drive-robot / evaluate ranges ------------------------------------------------------------
    add(
        "drive-robot",
        "episodes-zero",
        "drive-robot --episodes 0",
        "--episodes must be >= 1 and --max-actions >= 0",
    )
    add(
        "drive-robot",
        "objects-bad",
        "drive-robot --objects 9-3",
        "--objects '9-3': need 1 <= MIN <= MAX <= 20",
    )
    add(
        "drive-robot",
        "record-suffix",
        "drive-robot --max-actions 1 --record {ws}/x.txt",
        "--record {ws}/x.txt: must end in .mcap or .bag",
    )
    add(
        "evaluate",
        "episodes-zero",
        "evaluate --episodes 0 --out {ws}/study",
        "--episodes, --jobs and --max-actions must be >= 1",
    )
    add(
        "evaluate",
        "policies-bad",
        "evaluate --episodes 1 --policies nope --out {ws}/study",
        "--policies 'nope': choose from static, random, heuristic, svm, maxent, maxent-fg, maxent-cand, maxent-cand-fg, ranker-cand, ranker-cand-fg",
    )

    # -- inspect -----------------------------------------------------------------------------------
    add("inspect", "missing", "inspect {ws}/nope.bag", "{ws}/nope.bag: no such file or directory")
    add(
        "inspect",
        "profile-unknown",
        "inspect {ws}/rec.mcap --profile nope",
        f"topic profile 'nope': {REPO}/pipelines/profiles/nope.toml does not exist (known: xtion_openni2)",
    )
    # -- what else a careful user tries ----------------------------------------------------------
    for command, argv in (
        ("inspect", "inspect {ws}/plain.txt"),
        ("segment", "segment {ws}/plain.txt"),
        ("replay-online", "replay-online {ws}/plain.txt --weights {ws}/W.json"),
        ("extract-features", "extract-features {ws}/plain.txt --out {ws}/o.parquet --strict"),
    ):
        why = "{ws}/plain.txt: not a recording (expected a ROS1 .bag, a .mcap or a ROS2 bag directory)"
        if command == "extract-features":  # the executor retries a failed recording once
            why = f"1 recording(s) failed after 2 attempt(s): {{ws}}/plain.txt: {why}"
        add(command, "not-a-recording", argv, why)
    add(
        "inspect",
        "empty-dir",
        "inspect {ws}/cfgdir",
        "{ws}/cfgdir: directory has no metadata.yaml, not a ROS2 bag",
    )
    add(
        "segment",
        "frame-past-end",
        "segment {ws}/rec.mcap --frame 99",
        "--frame 99: {ws}/rec.mcap has 20 observation(s) (0..19)",
    )
    add(
        "extract-features",
        "jobs-zero",
        "extract-features {ws}/rec.mcap --out {ws}/o.parquet --jobs 0",
        "Invalid value for '--jobs': Input should be greater than or equal to 1 "
        "(see 'interseg extract-features -h')",
    )
    add(
        "extract-features",
        "textons-is-dir",
        "extract-features {ws}/rec.mcap --out {ws}/o.parquet --textons {ws}/somedir",
        "{ws}/somedir: not a texton codebook (unreadable JSON: [Errno 21] Is a directory: '{ws}/somedir')",
    )
    add(
        "drive-robot",
        "robot-unknown",
        "drive-robot --robot ur5",
        "--robot 'ur5' is not available (sim or ros2; a lab's own robot plugs in through "
        "interseg_cli.robot.protocol.Robot)",
    )
    add(
        "drive-robot",
        "policy-unknown",
        "drive-robot --policy nope",
        "--policy 'nope' is not one of expert, random, heuristic, maxent, svm, ranker",
    )
    add(
        "drive-robot",
        "ranker-without-weights",
        "drive-robot --policy ranker",
        "--policy ranker needs --weights R.json (a ranker from `interseg demonstrate`)",
    )
    add(
        "drive-robot",
        "ranker-given-weights",
        "drive-robot --max-actions 1 --policy ranker --weights {ws}/W.json",
        '{ws}/W.json: not an interseg ranker file (no "format": "interseg.ranker")',
    )
    add(
        "demonstrate",
        "learner-unknown",
        "demonstrate --out {ws}/dagger --learner tree",
        "--learner 'tree': choose maxent or ranker",
    )
    add(
        "evaluate",
        "dagger-learner-unknown",
        "evaluate --episodes 1 --policies ranker-cand --dagger-learner tree --out {ws}/study",
        "--dagger-learner 'tree': choose maxent or ranker",
    )
    add(
        "evaluate",
        "counterfactual-ranker-missing",
        "evaluate --counterfactual --episodes 1 --drivers ranker-cand --out {ws}/cf",
        "--drivers ranker-cand needs --candidate-ranker R.json (from `interseg demonstrate`)",
    )
    add(
        "drive-robot",
        "adapt-not-ranker",
        "drive-robot --policy maxent --adapt",
        "--adapt applies to --policy ranker (maxent and svm adapt unless --no-adapt)",
    )
    add(
        "drive-robot",
        "carry-ranker-without-adapt",
        "drive-robot --policy ranker --weights {ws}/W.json --carry-weights",
        "--carry-weights / --weights-out need the online update: --policy maxent or svm "
        "(no --no-adapt), or --policy ranker --adapt",
    )
    add(
        "drive-robot",
        "maxent-without-weights",
        "drive-robot --policy maxent",
        "--policy maxent needs --weights W.json (from `interseg train-maxent`)",
    )
    add(
        "drive-robot",
        "objects-text",
        "drive-robot --objects abc",
        "--objects 'abc': expected MIN-MAX, e.g. 3-8",
    )
    add(
        "drive-robot",
        "rrd-suffix",
        "drive-robot --episodes 2 --rrd {ws}/a.txt",
        "--rrd {ws}/a.txt: the file name must end in .rrd",
    )
    add(
        "drive-robot",
        "max-actions-negative",
        "drive-robot --max-actions -1",
        "--episodes must be >= 1 and --max-actions >= 0",
    )
    add("evaluate", "jobs-zero", "evaluate --jobs 0 --out {ws}/study", "--jobs 0: must be >= 1")
    add(
        "label",
        "two-modes",
        "label {ws}/F.parquet --out {ws}/o.parquet --from-reward --from-ground-truth",
        "give exactly one of --from-ground-truth, --from-reward, --from-csv FILE, --interactive "
        "(got --from-ground-truth, --from-reward)",
    )
    add(
        "label",
        "csv-missing",
        "label {ws}/F.parquet --out {ws}/o.parquet --from-csv {ws}/nope.csv",
        "{ws}/nope.csv: label CSV does not exist",
    )
    add(
        "label",
        "features-not-parquet",
        "label {ws}/plain.txt --out {ws}/o.parquet --from-ground-truth",
        "{ws}/plain.txt: not a readable Parquet table (Could not open Parquet input source "
        "'{ws}/plain.txt': Parquet magic bytes not found in footer. Either the file is corrupted or "
        "this is not a parquet file.)",
    )
    add(
        "train-maxent",
        "lambda-and-cv",
        "train-maxent {ws}/L.parquet --out {ws}/o.json --cv 3 --lambda 1",
        "give either a lambda or --cv K, not both",
    )
    add(
        "train-maxent",
        "lambda-text",
        "train-maxent {ws}/L.parquet --out {ws}/o.json --lambda abc",
        "Invalid value for '--lambda': Input should be a valid number, unable to parse string as a "
        "number (see 'interseg train-maxent -h')",
    )
    add(
        "train-maxent",
        "missing-out",
        "train-maxent {ws}/L.parquet",
        "Missing option '--out'. (see 'interseg train-maxent -h')",
    )
    add(
        "replay-online",
        "rrd-suffix",
        "replay-online {ws}/rec.mcap --weights {ws}/W.json --rrd {ws}/x.txt",
        "--rrd {ws}/x.txt: the Rerun log's name must end in .rrd",
    )
    add(
        "config",
        "set-bad-value",
        "config show --set sim.friction=abc",
        "config key 'sim.friction': expected float, got 'abc'",
    )
    add("config", "unknown-command", "nope-command", "No such command 'nope-command'. (see 'interseg -h')")
    return cases


CASES = _cases()


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not REAL_SCENE.is_dir() or not (FIXTURES / "sim_labels_random.mcap").is_file():
        pytest.skip("needs fixtures/bags and ../shared/real-rgbd")
    return build_workspace(tmp_path_factory.mktemp("bad_inputs"))


def snapshot(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (relative path -> digest); folders as ``dir``."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = f"link {os.readlink(p)}"
        else:
            out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def run_case(case: Case, ws: Path):
    argv = [a.replace("{ws}", str(ws)) for a in case.argv]
    return CliRunner().invoke(app, argv)


@pytest.mark.parametrize("case", CASES, ids=[f"{c.command}:{c.name}" for c in CASES])
def test_bad_input(case: Case, pristine: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ws = tmp_path / "ws"
    shutil.copytree(pristine, ws, symlinks=True)
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    res = run_case(case, ws)
    assert res.exception is None or isinstance(res.exception, SystemExit), f"traceback: {res.exception!r}"
    assert "Traceback" not in res.stderr
    assert res.exit_code == 2, res.output
    want = "error: " + case.error.replace("{ws}", str(ws))
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0] == want
    assert snapshot(tmp_path) == before
