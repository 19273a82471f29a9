"""Pushed-object vertex retention on live simulator pushes (issue 4's >= 90% criterion).

Usage: python -m bench.measure_tracking [--seeds 30] [--first-seed 0] [--actions 3]
       [--record-rate HZ] [--max-frames N] [--set perception_key=value ...] [--json OUT] [-v]
Every successful push/pull of the expert demonstrator is scored by
interseg_cli.eval.retention.sim_push_retention against the simulator's instance images.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

from interseg_cli.eval.retention import sim_push_retention, summarise
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.sim.config import SimConfig


def _parse(current: object, text: str) -> object:
    """A --set value typed like the current one (bools from true/false)."""
    if isinstance(current, bool):
        return text.lower() in ("1", "true", "yes")
    return type(current)(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--actions", type=int, default=3)
    ap.add_argument(
        "--record-rate", type=float, default=None, help="sim frames per second during a primitive"
    )
    ap.add_argument(
        "--max-frames", type=int, default=None, help="track through this many frames (online loop: 6)"
    )
    ap.add_argument("--set", action="append", default=[], help="perception key=value override")
    ap.add_argument("--json", default=None)
    ap.add_argument("-v", action="store_true", help="print every scored action")
    a = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    sim_cfg = SimConfig()
    if a.record_rate:
        sim_cfg = replace(sim_cfg, record_rate=a.record_rate)
    base = PerceptionConfig()
    pcfg = replace(base, **{k: _parse(getattr(base, k), v) for k, v in (kv.split("=", 1) for kv in a.set)})
    t0 = time.perf_counter()
    cases = sim_push_retention(
        range(a.first_seed, a.first_seed + a.seeds),
        actions=a.actions,
        config=pcfg,
        sim_config=sim_cfg,
        on_case=print if a.v else None,
        max_frames=a.max_frames,
    )
    s = summarise(cases)
    s["seconds"] = round(time.perf_counter() - t0, 1)
    print(
        f"retention {s['kept']}/{s['total']} = {s['share']:.3f} over {s['actions']} pushes "
        f"(object still segmented after: {s['kept_visible']}/{s['total_visible']} = {s['share_visible']:.3f}); "
        f"right share {s['right_share']:.3f}; graphs per pushed object {s['graphs_per_pushed_object_observed']:.2f} "
        f"observed / {s['graphs_per_pushed_object_updated']:.2f} updated; overlap F {s['f_observed']:.3f} "
        f"observed / {s['f_updated']:.3f} updated  ({s['seconds']:.0f} s)"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": s, "settings": vars(a), "cases": cases}, f, indent=1)


if __name__ == "__main__":
    main()
