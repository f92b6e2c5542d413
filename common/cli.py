"""`etc-cosim`: the command line. Parses arguments, runs, prints; no logic of its own."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from common import config, report
from common.config import ConfigError


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", type=Path, help="scenario TOML file (default: the paper's)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override one setting (repeatable)")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="etc-cosim", description=__doc__)
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario and print its report")
    _scenario_args(r)
    r.add_argument("--transport", choices=("memory",), default="memory")
    r.add_argument("--json", type=Path, help="write the report as JSON")
    r.add_argument("--trace", type=Path, help="write the full time series as .npz")
    r.add_argument("--quiet", action="store_true", help="do not print the report table")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        sc = config.load(args.scenario, args.overrides)
    except ConfigError as exc:
        print(f"etc-cosim: bad scenario: {exc}", file=sys.stderr)
        return 2
    if args.command == "run":
        from common.run import run_memory

        out = run_memory(sc)
        write_outputs(out.report, out.trace, args.json, args.trace, args.quiet)
    return 0


def write_outputs(rep: dict, trace: dict, json_path: Path | None, trace_path: Path | None,
                  quiet: bool) -> None:
    if not quiet:
        print(report.format_table(rep))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(rep, indent=2) + "\n")
    if trace_path is not None:
        trace_path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(trace_path, **trace)


if __name__ == "__main__":
    sys.exit(main())
