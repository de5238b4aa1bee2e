"""What the tick log (``--trace``) costs: wall time of the same episodes with and without it, and size.

Each (n, seed) episode runs twice in this process, without and with a trace file, alternating which
comes first so that drift falls on both, after one uncounted warm-up episode (the first episode
of a process pays for caches that later ones reuse). Per episode: the tick loop's wall time both ways
(the summary's ``wall_time_s``), the recorder's own time (its ``record_time_s``, in the end record),
the trace's size and ticks. Wall time on this machine; prints figures, asserts nothing. The target
(issue 8): under 5 % of the episode's wall time, and a 10-object trace under 5 MB.

Usage: python benchmarks/trace_cost.py [--objects 10] [--seeds 1-5] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import executive.drivers.pybullet_driver  # noqa: F401  (imported here, not inside the first episode)
from executive.bench import counts_arg
from executive.config import load_config
from executive.episode import run_episode
from executive.tracing import JsonlFile, read_trace

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_all import commit_label, machine_info, machine_text, today


def measure(n: int, seed: int, trace_dir: Path, traced_first: bool) -> dict[str, Any]:
    config = load_config(None, {"scenario.n_objects": n, "seed": seed, "method": "push-pick"})
    path = trace_dir / f"n{n}-seed{seed}.jsonl"
    runs: dict[str, dict[str, Any]] = {}
    for traced in ((True, False) if traced_first else (False, True)):
        summary = run_episode(config, trace=[JsonlFile(path)] if traced else ()).summary
        runs["traced" if traced else "plain"] = summary
    plain, traced_summary = runs["plain"], runs["traced"]
    if plain["robot_time_s"] != traced_summary["robot_time_s"]:
        times = f"{traced_summary['robot_time_s']} vs {plain['robot_time_s']} robot s"
        raise SystemExit(f"n={n} seed={seed}: the traced run differs from the plain one ({times})")
    end = read_trace(path)[-1]
    return {
        "objects": n, "seed": seed, "outcome": plain["outcome"], "ticks": end["ticks"],
        "wall_plain_s": plain["wall_time_s"], "wall_traced_s": traced_summary["wall_time_s"],
        "overhead_pct": round(100.0 * (traced_summary["wall_time_s"] / plain["wall_time_s"] - 1.0), 2),
        "record_time_s": end["record_time_s"],
        "record_pct": round(100.0 * end["record_time_s"] / traced_summary["wall_time_s"], 2),
        "trace_mb": round(path.stat().st_size / 1e6, 3),
        "bytes_per_tick": round(path.stat().st_size / max(1, end["ticks"])),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--objects", type=counts_arg, default=[10], help="object counts, e.g. 10 or 4,10")
    parser.add_argument("--seeds", type=counts_arg, default=[1, 2, 3, 4, 5], help="seeds, e.g. 1-5")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = parser.parse_args(argv)
    rows = []
    run_episode(load_config(None, {"scenario.n_objects": 3, "seed": 1, "method": "push-pick"}))  # warm-up
    with tempfile.TemporaryDirectory() as tmp:
        for i, (n, seed) in enumerate((n, s) for n in args.objects for s in args.seeds):
            rows.append(measure(n, seed, Path(tmp), traced_first=i % 2 == 0))
            r = rows[-1]
            print(f"n={n:2d} seed={seed:2d} {r['outcome']:8s} ticks {r['ticks']:5d}"
                  f"  wall {r['wall_plain_s']:6.2f} s -> {r['wall_traced_s']:6.2f} s"
                  f" ({r['overhead_pct']:+.1f} %)  recorder {r['record_pct']:.1f} %"
                  f"  trace {r['trace_mb']:.2f} MB ({r['bytes_per_tick']} B/tick)", flush=True)
    total_plain = sum(r["wall_plain_s"] for r in rows)
    total_traced = sum(r["wall_traced_s"] for r in rows)
    print()
    print(f"machine: {machine_text(machine_info())}; {today()}; commit {commit_label()}")
    overall = 100.0 * (total_traced / total_plain - 1)
    print(f"episodes: {len(rows)}; wall time with the trace: {overall:+.1f} % "
          f"(median per episode {statistics.median(r['overhead_pct'] for r in rows):+.1f} %); the recorder's "
          f"own time: {statistics.median(r['record_pct'] for r in rows):.1f} % of the wall time (median)")
    print(f"trace size: max {max(r['trace_mb'] for r in rows):.2f} MB, "
          f"median {statistics.median(r['bytes_per_tick'] for r in rows):.0f} bytes per tick")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
