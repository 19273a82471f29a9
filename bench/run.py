"""Run every benchmark module and write ``report.json`` and ``report.md``.

Each ``bench/bench_<name>.py`` exposes ``run(quick: bool = False) -> dict`` returning
``{"title": str, "rows": [{"metric": str, "value": float, "unit": str, "baseline": float | None,
"ratio": float | None, "note": str}], ...}``. Ratios compare against a baseline measured in the
same process, because these machines are noisy.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import platform
import sys
import time
import traceback
from pathlib import Path

import bench


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--only", default=None, help="comma-separated benchmark names")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if m.name.startswith("bench_"))
    if args.only:
        wanted = {f"bench_{n}" if not n.startswith("bench_") else n for n in args.only.split(",")}
        names = [n for n in names if n in wanted]
    report: dict = {"python": sys.version.split()[0], "machine": platform.machine(), "results": {}}
    failed = 0
    for name in names:
        t0 = time.perf_counter()
        print(f"bench: {name} ...", flush=True)
        try:
            res = importlib.import_module(f"bench.{name}").run(quick=args.quick)
        except Exception:  # a broken benchmark is reported, the others still run
            failed += 1
            res = {"title": name, "error": traceback.format_exc(), "rows": []}
        res["wall_s"] = round(time.perf_counter() - t0, 2)
        report["results"][name] = res
    (out / "report.json").write_text(json.dumps(report, indent=2, default=float))
    lines = ["# interseg benchmarks", ""]
    for name, res in report["results"].items():
        lines += [f"## {res.get('title', name)}", ""]
        if "error" in res:
            lines += ["```", res["error"], "```", ""]
            continue
        lines += ["| metric | value | unit | baseline | ratio | note |", "|---|---|---|---|---|---|"]
        for r in res.get("rows", []):

            def fmt(x: object) -> str:
                return "" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))

            lines.append(
                f"| {r['metric']} | {fmt(r.get('value'))} | {r.get('unit', '')} | "
                f"{fmt(r.get('baseline'))} | {fmt(r.get('ratio'))} | {r.get('note', '')} |"
            )
        lines.append("")
    (out / "report.md").write_text("\n".join(lines))
    print(f"bench: wrote {out / 'report.json'} and {out / 'report.md'}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
