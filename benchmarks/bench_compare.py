"""Engine speed of two checkouts in the same run: ``porosph bench`` (each case in a fresh
process, warm engine cache, 1 and 2 threads) of this checkout and of an older commit, rounds
alternating so that the machine's drift falls on both alike.

    python benchmarks/bench_compare.py --base 9682349 [--rounds 2]

The older commit is checked out with ``git worktree`` into a temporary folder and imported
through PYTHONPATH. Prints a table and writes benchmarks/results/bench_compare.json and
docs/benchmarks/bench_compare.md.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "benchmarks" / "results" / "bench_compare.json"
DOC = ROOT / "docs" / "benchmarks" / "bench_compare.md"
CASES = ["poiseuille_80", "morris_lattice_100", "morris_lattice_100_eulerian",
         "morris_lattice_100_creeping", "sc_40_dynamic", "sc_40_creeping"]


def bench(tree: Path, json_path: Path, cases):
    # built-in components only: an installed plugin may need the newer API
    env = dict(os.environ, PYTHONPATH=str(tree), POROSPH_DISABLE_PLUGIN_AUTOLOAD="1")
    subprocess.run([sys.executable, "-m", "porosph.bench", "--scaling", "--cases", *cases,
                    "--json", str(json_path)], env=env, cwd=tree, check=True)
    return json.loads(json_path.read_text())["rows"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the older commit")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--cases", nargs="*", default=CASES)
    a = ap.parse_args(argv)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                          capture_output=True, check=True).stdout.strip()
    runs = {"base": [], "head": []}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), a.base], cwd=ROOT,
                       check=True, capture_output=True)
        try:
            for r in range(a.rounds):
                for label, tree in (("base", base), ("head", ROOT)):
                    print(f"round {r + 1}: {label}", flush=True)
                    runs[label].append(bench(tree, Path(tmp) / f"{label}{r}.json", a.cases))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT,
                           check=False, capture_output=True)
    table = []
    for case in a.cases:
        for threads in (1, 2):
            med = {}
            for label in runs:
                vals = [row["particle_steps_per_s"] for rnd in runs[label] for row in rnd
                        if row["case"] == case and row["threads"] == threads]
                med[label] = statistics.median(vals)
            table.append({"case": case, "threads": threads, "base": med["base"],
                          "head": med["head"], "ratio": med["head"] / med["base"]})
    meta = {"base": a.base, "head": head, "rounds": a.rounds, "cpus": os.cpu_count(),
            "machine": platform.processor() or platform.machine(),
            "measure": "median particle-steps per second over the rounds (porosph bench, "
                       "2000 steps in 2D, 100 in 3D, warm engine cache)"}
    DATA.parent.mkdir(parents=True, exist_ok=True)
    DATA.write_text(json.dumps({"meta": meta, "table": table, "runs": runs}, indent=1) + "\n")
    lines = [f"# Engine speed: {head} against {a.base}", "",
             f"`python benchmarks/bench_compare.py --base {a.base} --rounds {a.rounds}`: "
             f"`porosph bench` of both checkouts in the same run, rounds alternating, on "
             f"{os.cpu_count()} CPUs; the median particle-steps per second of the rounds "
             "(data: benchmarks/results/bench_compare.json).", "",
             f"| case | threads | {a.base} M/s | {head} M/s | ratio |", "|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['case']} | {t['threads']} | {t['base'] / 1e6:.3f} | "
                     f"{t['head'] / 1e6:.3f} | {t['ratio']:.3f} |")
    DOC.write_text("\n".join(lines) + "\n")
    print("\n".join(lines[4:]))
    print(f"wrote {DATA} and {DOC}")


if __name__ == "__main__":
    main()
