"""Command line: ``executive run`` runs one sorting episode and prints its report.

Exit codes: 0 when the run ended normally (sorted or not), 2 on invalid input (one line on stderr,
no traceback), 1 on an internal error.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NoReturn

from executive.config import ConfigError, load_config
from executive.report import ActionRecord

EXIT_INVALID_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INVALID_INPUT, f"{self.prog}: error: {message}\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="executive", description=__doc__.splitlines()[0] if __doc__ else None)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = commands.add_parser("run", help="run one sorting episode")
    run.add_argument("--driver", choices=["pybullet"], help="robot driver (default: from config)")
    run.add_argument("--objects", type=_positive_int, help="number of objects (3-10 in the paper)")
    run.add_argument("--seed", type=_int, help="episode seed: same seed, same scene and run")
    run.add_argument("--method", choices=["push-pick", "pick"], help="Push+Pick&Place or Pick&Place only")
    run.add_argument("--config", type=Path, help="scenario/robot config file (YAML); flags override it")
    run.add_argument("--tree", type=Path, help="tree file (default: trees/<method>.yaml)")
    run.add_argument("--json", type=Path, dest="json_path", help="write the run summary as JSON here")
    run.add_argument("--quiet", action="store_true", help="print only the summary")
    return parser


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    overrides: dict[str, Any] = {}
    if args.driver is not None:
        overrides["driver"] = args.driver
    if args.objects is not None:
        overrides["scenario.n_objects"] = args.objects
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.method is not None:
        overrides["method"] = args.method
    return overrides


def _print_summary(summary: dict[str, Any]) -> None:
    actions = ", ".join(f"{k} {v}" for k, v in sorted(summary["actions"].items())) or "none"
    print(
        f"summary: method {summary['method']} seed {summary['seed']} objects {summary['objects']} "
        f"perception {summary['perception']}\n"
        f"  sorted {str(summary['sorted']).lower()} ({summary['outcome']}), "
        f"misplaced {summary['misplaced']}\n"
        f"  actions {actions}\n"
        f"  robot time {summary['robot_time_s']:.2f} s, planning {summary['planning_time_s']:.3f} s, "
        f"wall {summary['wall_time_s']:.1f} s"
    )


def cmd_run(args: argparse.Namespace) -> int:
    from executive.episode import run_episode
    from executive.trees import TreeFileError

    try:
        config = load_config(args.config, _overrides(args))
    except ConfigError as err:
        print(f"executive: invalid config: {err}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.tree is not None and not args.tree.is_file():
        print(f"executive: --tree: no such file: {args.tree}", file=sys.stderr)
        return EXIT_INVALID_INPUT

    def on_action(record: ActionRecord) -> None:
        if not args.quiet:
            print(record.line(), flush=True)

    try:
        result = run_episode(config, tree_path=args.tree, on_action=on_action)
    except (ConfigError, TreeFileError) as err:
        print(f"executive: invalid input: {err}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    _print_summary(result.summary)
    if args.json_path is not None:
        args.json_path.parent.mkdir(parents=True, exist_ok=True)
        args.json_path.write_text(json.dumps(result.summary, indent=2) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "run":
        return cmd_run(args)
    return EXIT_INVALID_INPUT


if __name__ == "__main__":
    sys.exit(main())
