"""``hilgw protocol RUN -o protocol.pdf|.html``: the signed-off form of a finished run.

RUN is the folder ``hilgw simulate --out`` or ``hilgw run --out`` wrote (with
``compare.json`` where ``hilgw compare --json`` wrote one into it), or a run's id in the
run catalog (``hilgw runs list``): then the folder, the profile the run ran with, its hash
and its start time come from the catalog. The format follows the output's suffix. Exit 0
when the protocol was written, 2 on invalid input (a folder without report.json, a
corrupt summary.json, an unknown run id: the message names the file or the id).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.catalog.register import add_catalog_argument

if TYPE_CHECKING:
    import datetime as dt

    from hilgw.profile.schema import Profile

FORMATS = {".pdf": "pdf", ".html": "html", ".htm": "html"}


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "protocol", help="the test protocol of a finished run as PDF or HTML, to sign"
    )
    parser.add_argument(
        "run_folder", metavar="RUN", help="a run's --out DIR, or its id in the run catalog"
    )
    parser.add_argument(
        "-o", "--output", type=Path, required=True, metavar="FILE", help="protocol.pdf or .html"
    )
    parser.add_argument("--operator", default="", metavar="NAME", help="who ran the test")
    parser.add_argument(
        "--profile",
        default=None,
        metavar="P",
        help="the bench's profile for a run folder (default: the default bench; a folder "
        "does not record it); a catalog id brings the profile the run ran with",
    )
    parser.add_argument(
        "--serial", default=None, metavar="TEXT", help="engine serial number (not in profiles)"
    )
    add_catalog_argument(parser)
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
    started: dt.datetime | None = None
    if Path(args.run_folder).exists() or args.profile is not None:
        run_data = read_run(resolve_run(args.run_folder))
        profile_path = resolve(args.profile, "device_profiles", DEFAULT_PROFILE)
        profile, source = load_profile(profile_path), profile_path.name
    else:
        folder, profile, source, started = _from_catalog(args.run_folder, args.catalog)
        run_data = read_run(folder)
    try:
        protocol = build_protocol(
            run_data,
            profile,
            profile_source=source,
            operator=args.operator,
            serial=args.serial,
            version=__version__,
            started=started,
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


def _from_catalog(run_id: str, catalog: str | None) -> tuple[Path, Profile, str, dt.datetime]:
    """The run's folder, profile and start from the catalog (RUN was no folder)."""
    import datetime as dt

    from hilgw.catalog.register import catalog_url
    from hilgw.catalog.store import Catalog
    from hilgw.errors import ConfigError
    from hilgw.profile.schema import Profile
    from hilgw.results.protocol_data import resolve_run

    url = catalog_url(catalog)
    if url is None:
        raise ConfigError("no such run folder, and the catalog is off", source=run_id)
    with Catalog(url) as store:
        record = store.get(run_id)
    folders = [Path(f) for f in record.folders if (Path(f) / "report.json").is_file()]
    if not folders:
        raise ConfigError(
            f"run {record.id} has no folder with report.json (its folders: "
            f"{', '.join(record.folders) or 'none'})",
            source=run_id,
        )
    profile = Profile.model_validate(record.profile)
    started = dt.datetime.fromtimestamp(record.summary.started_wall_s, tz=dt.timezone.utc)
    return resolve_run(str(folders[0])), profile, f"run {record.id} (catalog)", started
