"""The paper's experiment as a sweep: every method on the same seeded scenes, resumable, summarised.

One episode is identified by (method, objects, seed); its summary (the ``executive run --json`` keys
plus ``objects_moved_per_push`` and a digest of the initial scene) is appended to ``episodes.jsonl``
as soon as it ends, so an interrupted sweep resumes where it stopped and a finished one does no work.
Episodes run in worker processes (a local process pool, or one Ray task each on an existing cluster with
``executive bench --ray``, see :mod:`executive.bench_ray`); each builds its own scene from its seed, so
the same seed gives the same scene for every method (the digest makes that checkable). The summary
compares robot time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import statistics
import sys
from collections.abc import Callable, Generator, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, TypeVar

from executive.bench_traces import TRACES_DIR, episode_name, run_keeping_failed_trace, store_traces
from executive.config import load_config

METHODS = ("push-pick", "pick")
EPISODES_FILE = "episodes.jsonl"


@dataclass(frozen=True, order=True)
class EpisodeKey:
    method: str
    objects: int
    seed: int


def parse_counts(text: str) -> list[int]:
    """'3-10' or '3,5,7' (or a mix) -> sorted unique ints; ValueError names the bad part."""
    values: set[int] = set()
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise ValueError(f"{part!r} is not a count or a range like 3-10") from None
        if first < 1 or last < first:
            raise ValueError(f"{part!r}: counts must be >= 1 and ranges increasing")
        values.update(range(first, last + 1))
    return sorted(values)


def counts_arg(text: str) -> list[int]:
    """:func:`parse_counts` as an argparse ``type=`` (its error becomes the usage error)."""
    try:
        return parse_counts(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def scene_digest(objects: Iterable[dict[str, Any]]) -> str:
    """A short hash of the initial scene (ids, colours, positions to 0.1 mm)."""
    text = json.dumps(
        [[o["id"], o["colour"], round(o["xy_m"][0], 4), round(o["xy_m"][1], 4)] for o in objects]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_one(key: EpisodeKey, config_path: str | None) -> dict[str, Any]:
    """One episode in this process; the record appended to episodes.jsonl."""
    config = load_config(
        config_path, {"method": key.method, "scenario.n_objects": key.objects, "seed": key.seed}
    )
    summary, result = run_keeping_failed_trace(config)  # a failed episode's trace: <out>/traces/
    initial = result.log.perceptions[0][1] if result.log.perceptions else ()
    summary["scene"] = scene_digest(
        {"id": o.object_id, "colour": o.colour.value, "xy_m": o.p_table_object} for o in initial
    )
    summary["objects_moved_per_push"] = [
        a["objects_moved"] for a in summary["action_log"] if a["kind"] == "push" and not a["failure"]
    ]
    return summary


def read_done(path: Path) -> dict[EpisodeKey, dict[str, Any]]:
    """Finished episodes in an episodes.jsonl (a torn last line from an interrupted run is ignored)."""
    done: dict[EpisodeKey, dict[str, Any]] = {}
    if not path.exists():
        return done
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
            key = EpisodeKey(record["method"], int(record["objects"]), int(record["seed"]))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            continue
        done[key] = record
    return done


class BackendError(Exception):
    """A backend could not start, before any of its episodes ran (e.g. no Ray cluster at an address)."""


K = TypeVar("K")
Record = dict[str, Any]
Runner = Callable[[EpisodeKey, str | None], Record]
Results = Generator[tuple[EpisodeKey, Record], None, None]
Backend = Callable[[Sequence[EpisodeKey], str | None, Runner], Results]
"""Where the episodes run: ``backend(todo, config_path, runner)`` runs ``runner(key, config_path)`` for
every key, somewhere, and yields each ``(key, record)`` as soon as that episode ends, in any order. It is
a generator so that :func:`sweep` can close it when its loop ends or fails (an error, Ctrl-C): its
``finally`` then releases the workers or the cluster connection."""


def process_pool(jobs: int) -> Backend:
    """The local backend: ``jobs`` worker processes on this machine."""

    def run(todo: Sequence[EpisodeKey], config_path: str | None, runner: Runner) -> Results:
        yield from pooled(lambda: ProcessPoolExecutor(max_workers=max(1, jobs)), todo, config_path, runner)

    return run


def isolated_executor(workers: int, preload: Sequence[str]) -> ProcessPoolExecutor:
    """Worker processes that each run one episode, forked from a forkserver that has imported
    ``preload``: an episode sees nothing a previous one left in its process (imports aside)."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(preload))
    return ProcessPoolExecutor(max_workers=max(1, workers), mp_context=context, max_tasks_per_child=1)


def append_records(
    path: Path, results: Iterable[tuple[K, Record]]
) -> Generator[tuple[K, Record], None, None]:
    """Append each record to the jsonl at ``path`` as it arrives, flushed, and pass it on: a run
    interrupted at any point loses at most the episodes still running."""
    with path.open("a") as log:
        if log.tell() and not path.read_bytes().endswith(b"\n"):
            log.write("\n")  # end a torn last line, or the first new record would join it
        for key, record in results:
            log.write(json.dumps(record) + "\n")
            log.flush()
            yield key, record


def pooled(
    make_pool: Callable[[], ProcessPoolExecutor],
    todo: Sequence[K],
    config_path: str | None,
    runner: Callable[[K, str | None], Record],
) -> Generator[tuple[K, Record], None, None]:
    """Run ``runner(key, config_path)`` for every key in a pool, yielding each record as it ends."""
    pool = make_pool()
    try:
        futures = {pool.submit(runner, key, config_path): key for key in todo}
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # on an error, only running episodes finish


def sweep(
    out_dir: Path,
    counts: Sequence[int],
    seeds: Sequence[int],
    jobs: int = 1,
    config_path: Path | None = None,
    methods: Sequence[str] = METHODS,
    progress: TextIO | None = sys.stderr,
    runner: Runner = run_one,
    backend: Backend | None = None,
) -> list[Record]:
    """Run the missing episodes of the sweep (appending each), then return every record of it.

    ``backend`` runs them (default: a local pool of ``jobs`` processes; ``jobs`` is unused otherwise);
    it is only started when some episode is missing, so a finished sweep does no work and connects to
    nothing.
    """
    load_config(config_path)  # an invalid config fails here, before any episode starts
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / EPISODES_FILE
    wanted = [EpisodeKey(m, n, s) for n in counts for s in seeds for m in methods]
    done = read_done(path)
    todo = [k for k in wanted if k not in done]
    config_arg = None if config_path is None else str(config_path)
    total, finished = len(wanted), len(wanted) - len(todo)
    _progress(progress, finished, total)
    try:
        if todo:
            run = process_pool(jobs) if backend is None else backend
            with closing(run(todo, config_arg, runner)) as results:
                traced = store_traces(results, out_dir / TRACES_DIR, episode_name)
                for key, record in append_records(path, traced):
                    done[key] = record
                    finished += 1
                    _progress(progress, finished, total)
    finally:  # end the progress line, also before an error's message
        if progress is not None:
            progress.write("\n")
    return [done[k] for k in wanted]


def _progress(stream: TextIO | None, finished: int, total: int) -> None:
    if stream is None:
        return
    width = 30
    filled = width * finished // max(total, 1)
    stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {finished}/{total} episodes")
    stream.flush()


# --- summary ----------------------------------------------------------------------------------------


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per (method, n): mean/median/std robot time and success; per n and overall, the time ratio."""
    counts = sorted({r["objects"] for r in records})
    methods = [m for m in METHODS if any(r["method"] == m for r in records)]
    rows = []
    for n in counts:
        row: dict[str, Any] = {"objects": n}
        for m in methods:
            times = [r["robot_time_s"] for r in records if r["objects"] == n and r["method"] == m]
            sorted_share = [r["sorted"] for r in records if r["objects"] == n and r["method"] == m]
            row[m] = {
                "episodes": len(times),
                "mean_s": statistics.fmean(times),
                "median_s": statistics.median(times),
                "std_s": statistics.stdev(times) if len(times) > 1 else 0.0,
                "success_rate": sum(sorted_share) / len(sorted_share),
            }
        if {"push-pick", "pick"} <= set(methods):
            row["ratio"] = row["push-pick"]["mean_s"] / row["pick"]["mean_s"]
            row["reduction_pct"] = 100.0 * (1.0 - row["ratio"])
        rows.append(row)
    totals = {m: sum(r["robot_time_s"] for r in records if r["method"] == m) for m in methods}
    ratio = totals["push-pick"] / totals["pick"] if {"push-pick", "pick"} <= set(methods) else None
    pushes = [k for r in records if r["method"] == "push-pick" for k in r.get("objects_moved_per_push", [])]
    return {
        "rows": rows,
        "ratio": ratio,
        "reduction_pct": None if ratio is None else 100.0 * (1.0 - ratio),
        "episodes": len(records),
        "sorted": {m: sum(r["sorted"] for r in records if r["method"] == m) for m in methods},
        "mean_objects_moved_per_push": statistics.fmean(pushes) if pushes else None,
        "planning_time_s": {
            m: sum(r["planning_time_s"] for r in records if r["method"] == m) for m in methods
        },
    }


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = [
        "| n | Push+P&P mean s (median, std) | P&P mean s (median, std) | ratio | reduction | sorted |",
        "|---|---|---|---|---|---|",
    ]
    for row in summary["rows"]:
        pp, pk = row.get("push-pick"), row.get("pick")

        def cell(stats: dict[str, Any] | None) -> str:
            if stats is None:
                return "-"
            return f"{stats['mean_s']:.1f} ({stats['median_s']:.1f}, {stats['std_s']:.1f})"

        ratio = f"{row['ratio']:.3f}" if "ratio" in row else "-"
        reduction = f"{row['reduction_pct']:.1f}%" if "reduction_pct" in row else "-"
        success = " / ".join(
            f"{100 * stats['success_rate']:.0f}%" for stats in (pp, pk) if stats is not None
        )
        lines.append(f"| {row['objects']} | {cell(pp)} | {cell(pk)} | {ratio} | {reduction} | {success} |")
    if summary["ratio"] is not None:
        lines.append("")
        lines.append(
            f"Overall ratio of Push+P&P to P&P robot time: **{summary['ratio']:.3f}** "
            f"({summary['reduction_pct']:.1f}% less time); sorted: "
            + ", ".join(f"{m} {k}/{summary['episodes'] // len(summary['sorted'])}"
                        for m, k in summary["sorted"].items())
        )
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], out_dir: Path) -> list[Path]:
    """Mean task time vs n with std error bars per method, and the ratio: PNG and SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    n = [r["objects"] for r in rows]
    figure, (ax_time, ax_ratio) = plt.subplots(
        2, 1, figsize=(6.4, 6.0), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    for method, label, marker in (("pick", "Pick&Place", "s"), ("push-pick", "Push+Pick&Place", "o")):
        if not all(method in r for r in rows):
            continue
        ax_time.errorbar(
            n, [r[method]["mean_s"] for r in rows], yerr=[r[method]["std_s"] for r in rows],
            marker=marker, capsize=3, label=label,
        )
    ax_time.set_ylabel("robot time per episode (s)")
    ax_time.legend()
    ax_time.grid(alpha=0.3)
    if all("ratio" in r for r in rows):
        ax_ratio.plot(n, [r["ratio"] for r in rows], marker="o", color="black", label="this executive")
        ax_ratio.axhline(0.721, linestyle="--", color="grey", label="paper (0.721)")
        ax_ratio.axhline(1.0, linestyle=":", color="grey")
        ax_ratio.legend(fontsize="small")
    ax_ratio.set_ylabel("Push+P&P / P&P")
    ax_ratio.set_xlabel("number of objects")
    ax_ratio.grid(alpha=0.3)
    figure.tight_layout()
    paths = [out_dir / "figure.png", out_dir / "figure.svg"]
    for path in paths:
        figure.savefig(path, dpi=120)
    plt.close(figure)
    return paths


def write_outputs(records: Sequence[dict[str, Any]], out_dir: Path) -> dict[str, Any]:
    summary = summarise(records)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out_dir / "summary.md").write_text(summary_markdown(summary))
    plot(summary, out_dir)
    return summary

