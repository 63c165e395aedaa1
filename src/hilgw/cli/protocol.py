"""``hilgw protocol RUN -o protocol.pdf|.html``: the signed-off form of a finished run.

RUN is the folder ``hilgw simulate --out`` or ``hilgw run --out`` wrote (with
``compare.json`` where ``hilgw compare --json`` wrote one into it). The format follows
the output's suffix. Exit 0 when the protocol was written, 2 on invalid input (a folder
without report.json, a corrupt summary.json: the message names the file).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

FORMATS = {".pdf": "pdf", ".html": "html", ".htm": "html"}


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "protocol", help="the test protocol of a finished run as PDF or HTML, to sign"
    )
    parser.add_argument("run_folder", metavar="RUN", help="a run's --out DIR")
    parser.add_argument(
        "-o", "--output", type=Path, required=True, metavar="FILE", help="protocol.pdf or .html"
    )
    parser.add_argument("--operator", default="", metavar="NAME", help="who ran the test")
    parser.add_argument(
        "--profile",
        default=None,
        metavar="P",
        help="the bench's profile (default: the default bench); the run folder does not "
        "record it, so the protocol shows this profile and its hash",
    )
    parser.add_argument(
        "--serial", default=None, metavar="TEXT", help="engine serial number (not in profiles)"
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw import __version__
    from hilgw.errors import ConfigError
    from hilgw.files import check_output_file
    from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve
    from hilgw.results.protocol_data import read_run, resolve_run
    from hilgw.results.protocol_model import build_protocol

    kind = FORMATS.get(args.output.suffix.lower())
    if kind is None:
        raise ConfigError("the protocol is written as .pdf or .html", source=str(args.output))
    check_output_file(args.output, "--output")
    run_data = read_run(resolve_run(args.run_folder))
    profile_path = resolve(args.profile, "device_profiles", DEFAULT_PROFILE)
    profile = load_profile(profile_path)
    try:
        protocol = build_protocol(
            run_data,
            profile,
            profile_source=profile_path.name,
            operator=args.operator,
            serial=args.serial,
            version=__version__,
        )
    except ConfigError:
        raise
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        # JSON of the right shape at the top but edited inside (a mode without its mean)
        raise ConfigError(
            f"a value is not as hilgw writes it ({type(exc).__name__}: {exc})",
            source=f"{run_data.folder / 'report.json'} or {run_data.folder / 'summary.json'}",
        ) from exc
    # rendered beside the target and renamed into place: a form that failed halfway
    # is never left where the finished one is looked for
    partial = args.output.with_name(f".{args.output.name}.partial")
    try:
        if kind == "pdf":
            from hilgw.results.protocol_pdf import write_pdf

            write_pdf(protocol, partial)
        else:
            from hilgw.results.protocol_html import write_html

            write_html(protocol, partial)
        partial.replace(args.output)
    finally:
        partial.unlink(missing_ok=True)
    print(f"wrote {args.output} ({protocol.verdict})")
    return 0
