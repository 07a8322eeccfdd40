"""The ``shh`` command line."""
from __future__ import annotations

import argparse
import os
import sys

DEFAULT_LMAX = 8


def positive_bound(text: str) -> int:
    """argparse type for --lmax: an integer >= 1."""
    try:
        value = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--lmax must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"--lmax must be at least 1, got {value}")
    return value


def check_writable(path: str) -> None:
    """Fail before any work if ``path`` cannot be written (so nothing is computed and lost)."""
    if os.path.isdir(path):
        raise SystemExit(f"shh: error: --out {path!r} is a directory, expected a file path")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise SystemExit(f"shh: error: --out {path!r}: directory {parent!r} does not exist")
    if os.path.exists(path) and not os.access(path, os.W_OK) or not os.access(parent, os.W_OK):
        raise SystemExit(f"shh: error: --out {path!r} is not writable")


def write_output(text: str, out: str | None) -> None:
    if out is None:
        sys.stdout.write(text)
        return
    try:
        with open(out, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    except OSError as exc:
        raise SystemExit(f"shh: error: cannot write --out {out!r}: {exc.strerror}") from None


def _progress(done, total, item):
    if not sys.stderr.isatty():
        return
    width = 30
    filled = width * done // max(total, 1)
    label = "" if item is None else f"Eq. {item.equation} {item.item}"[:40]
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {label:40}")
    if item is None:
        sys.stderr.write("\n")
    sys.stderr.flush()


def cmd_audit(args) -> int:
    from .audit import run_audit
    from .audit.report import to_json, to_markdown

    if args.out is not None:
        check_writable(args.out)
    results = run_audit(args.lmax, progress=_progress)
    text = to_json(results) if args.format == "json" else to_markdown(results, args.lmax)
    write_output(text, args.out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shh",
        description="Spherical-harmonics Hessian toolkit: derive, audit and emit SH values, gradients, Hessians.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    audit = sub.add_parser(
        "audit", help="check every equation of the supplement against the ground truth",
        description="Check Eqs. (1)-(37) and Fig. 1 of the supplement line by line; report verdicts, "
                    "corrected forms and smallest counterexamples.")
    audit.add_argument("--lmax", type=positive_bound, default=DEFAULT_LMAX,
                       help=f"highest degree l checked (default {DEFAULT_LMAX})")
    audit.add_argument("--format", choices=("md", "json"), default="md", help="output format (default md)")
    audit.add_argument("--out", metavar="PATH", default=None, help="write to PATH instead of standard output")
    audit.set_defaults(func=cmd_audit)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
