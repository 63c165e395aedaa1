"""``hilgw profile``: check a profile, print its schema, export what is generated from it.

* ``check``: validate and report every problem with file and field (exit 2 on any),
  and warn (on standard error, exit code unchanged) about every listener the network
  reaches without authentication (:mod:`hilgw.profile.exposure`);
* ``show``: the profile's file as written, or with ``--resolved`` merged with the files
  its ``extends`` chain names, every key a child sets marked with its file and line;
* ``schema``: the JSON Schema of profiles, for editors;
* ``export-dbc`` (cp1252, as Vector tools write it), ``export-modbus-map`` (.csv or .md),
  ``export-zenoh-keys`` (text, or an EDS-like JSON by ``.json`` or ``--format json``);
* ``export-icd``: the interface control document (.md, .html, or .pdf through headless
  Chromium), every claim of it checked against the running bench by the tests;
* ``export-model`` / ``export-load``: the paper's .xml plant model and .csv load model;
* ``import-model``: a new profile YAML with a model XML (and load CSV) applied.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from hilgw.cli.common import add_profile_argument
from hilgw.endpoints.can.layout import CanLayout
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.zenoh.kind import ZenohKeys

if TYPE_CHECKING:
    from hilgw.profile.loader import FieldOrigins, ResolvedProfile


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "profile", help="check, export and convert device profiles"
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    check = actions.add_parser("check", help="validate a profile and report every problem")
    add_profile_argument(check)
    show = actions.add_parser(
        "show", help="print a profile (--resolved: merged with its extends chain)"
    )
    add_profile_argument(show)
    show.add_argument(
        "--resolved",
        action="store_true",
        help="merge the files its extends chain names; mark every key a child sets "
        "with '# from FILE:LINE'",
    )
    actions.add_parser("schema", help="print the JSON Schema of device profiles")
    for name, help_text in (
        ("export-dbc", "write the DBC file"),
        ("export-modbus-map", "write the Modbus register map (.csv or .md by suffix)"),
        ("export-zenoh-keys", "write the Zenoh key expressions (JSON by .json or --format)"),
        ("export-icd", "write the interface control document (.md, .html or .pdf by suffix)"),
        ("export-model", "write the plant model as the paper's .xml"),
        ("export-load", "write the load model as the paper's .csv"),
    ):
        action = actions.add_parser(name, help=help_text)
        add_profile_argument(action)
        action.add_argument(
            "-o",
            "--output",
            type=Path,
            default=None,
            metavar="FILE",
            help="output file (default: standard output)",
        )
        if name == "export-zenoh-keys":
            action.add_argument(
                "--format",
                choices=("text", "json"),
                default=None,
                help="text: key, kind, unit a line; json: every key described "
                "(default: json for a .json output, else text)",
            )
    imp = actions.add_parser("import-model", help="apply a model .xml (and load .csv)")
    add_profile_argument(imp)
    imp.add_argument("--model", type=Path, required=True, metavar="MODEL.xml")
    imp.add_argument("--load", type=Path, default=None, metavar="LOAD.csv")
    imp.add_argument("-o", "--output", type=Path, required=True, metavar="PROFILE.yaml")
    parser.set_defaults(run=run)


def _emit(text: str | bytes, output: Path | None) -> None:
    """``text`` (UTF-8) or bytes as they are (the cp1252 DBC) to ``output`` or stdout."""
    if output is not None:
        output.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
        print(f"wrote {output}", file=sys.stderr)
    elif isinstance(text, str):
        sys.stdout.write(text)
    elif (buffer := getattr(sys.stdout, "buffer", None)) is not None:
        sys.stdout.flush()
        buffer.write(text)
        buffer.flush()
    else:  # a text-only stdout (redirected in-process): the DBC's cp1252 decoded
        sys.stdout.write(text.decode("cp1252"))


def run(args: argparse.Namespace) -> int:
    from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve
    from hilgw.profile.schema import Profile

    if args.action == "schema":
        print(json.dumps(Profile.model_json_schema(), indent=2))
        return 0
    if getattr(args, "output", None) is not None:
        from hilgw.files import check_output_file

        check_output_file(args.output, "--output")
    source = str(resolve(args.profile, "device_profiles", DEFAULT_PROFILE))
    if args.action == "check":
        return _check(source)
    if args.action == "show":
        return _show(Path(source), resolved=args.resolved)
    profile = load_profile(source)
    if args.action == "import-model":
        return _import_model(args, profile)
    if args.action == "export-model":
        from hilgw.profile.model_files import model_xml

        _emit(model_xml(profile), args.output)
        return 0
    if args.action == "export-load":
        from hilgw.profile.model_files import load_csv

        _emit(load_csv(profile), args.output)
        return 0
    from hilgw.profile.artifacts import build_artifacts

    artifacts = build_artifacts(profile, source)
    artifacts.raise_problems(source)
    if args.action == "export-dbc":
        from hilgw.endpoints.can.dbc import dbc_bytes

        _emit(dbc_bytes(artifacts.view("can", CanLayout), profile.bench.id), args.output)
    elif args.action == "export-modbus-map":
        from hilgw.endpoints.modbus.register_map import register_map_csv, register_map_markdown

        markdown = args.output is not None and args.output.suffix.lower() == ".md"
        text = (
            register_map_markdown(artifacts.view("modbus", RegisterMap), profile.bench.name)
            if markdown
            else register_map_csv(artifacts.view("modbus", RegisterMap))
        )
        _emit(text, args.output)
    elif args.action == "export-icd":
        return _export_icd(profile, artifacts, args.output)
    elif _zenoh_json(args):
        from hilgw.endpoints.zenoh.key_doc import key_doc_json

        _emit(key_doc_json(profile, artifacts), args.output)
    else:  # export-zenoh-keys as text
        lines = [
            f"{e.key}\t{e.kind}\t{e.channel.unit if e.channel else ''}"
            for e in artifacts.view("zenoh", ZenohKeys)
        ]
        _emit("\n".join(lines) + "\n", args.output)
    return 0


def _check(source: str) -> int:
    """``profile check``: the validation pass of every command (``run``, ``simulate``,
    ``steady``), so a profile checked OK is one they accept; every problem is raised at
    once as ``file:line: field: message`` lines (exit 2), else a summary is printed and
    each exposure warning as ``warning: file:line: field: message`` on standard error."""
    from hilgw.profile.artifacts import build_artifacts
    from hilgw.profile.exposure import listener_warnings
    from hilgw.profile.loader import resolve_profile
    from hilgw.validation import check_profile

    profile = check_profile(source, "check")  # inherited fields named at the parent's line
    artifacts = build_artifacts(profile, source)
    registry = artifacts.registry
    counts = {g: len(registry.group(g)) for g in ("scp", "discrete", "rcp", "command")}
    print(f"{source}: OK (for run, simulate and steady)")
    resolved = resolve_profile(Path(source))
    chain = resolved.chain
    if len(chain) > 1:
        print(f"  extends {' -> '.join(chain[1:])}")
    print(
        f"  bench {profile.bench.id}: {counts['scp']} SCP analog, {counts['discrete']} "
        f"discrete, {counts['rcp']} RCP channels, {counts['command']} commands"
    )
    can = artifacts.view("can", CanLayout)
    modbus = artifacts.view("modbus", RegisterMap)
    zenoh = artifacts.view("zenoh", ZenohKeys)
    print(
        f"  CAN: {len(can.frames)} frames, bus load "
        f"{can.bus_load():.1%} of {profile.endpoints.can.bitrate} bit/s"
    )
    print(f"  Modbus: {len(modbus.entries)} entries; Zenoh: {len(zenoh)} keys")
    for field, message in listener_warnings(profile):
        print(f"warning: {resolved.problem(field, message)}", file=sys.stderr)
    return 0


def _show(path: Path, *, resolved: bool) -> int:
    """``profile show``: the file as written, or merged with its ``extends`` chain (a
    base too: it is shown, not run), every key a child sets marked with its origin, so a
    reader sees each override without diffing the files."""
    from hilgw.files import MAX_PROFILE_BYTES, read_text_file
    from hilgw.profile.loader import resolve_profile

    if not resolved:
        _emit(read_text_file(path, "profile", MAX_PROFILE_BYTES), None)
        return 0
    _emit(render_resolved(resolve_profile(path, allow_abstract=True)), None)
    return 0


def render_resolved(resolved: ResolvedProfile) -> str:
    """A :class:`~hilgw.profile.loader.ResolvedProfile` as YAML (it loads back to the
    merged mapping), each key or list item a file other than the root set marked with a
    trailing ``# from FILE:LINE``; a marked section's contents are not marked again when
    they come from the same file."""
    chain = resolved.chain
    root = chain[-1]
    names = " extends ".join(Path(source).name for source in chain)
    out = [
        f"# {names} (resolved)",
        f"# keys without a trailing 'from FILE:LINE' comment are set by {Path(root).name}",
    ]
    _render(resolved.data, (), 0, root, resolved.origins, out)
    return "\n".join(out) + "\n"


def _scalar(value: Any) -> str:
    """One value in flow style on one line (a scalar, or a list or mapping of them)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 30, allow_unicode=True)
    return text.removesuffix("\n").removesuffix("\n...").strip()


def _is_block(value: Any) -> bool:
    """Whether ``value`` is written as an indented block (it holds mappings or lists)."""
    if isinstance(value, dict):
        return bool(value)
    if isinstance(value, list):
        return any(isinstance(item, (dict, list)) and item for item in value)
    return False


def _render(
    value: Any,
    at: tuple[str | int, ...],
    indent: int,
    parent: str,
    origins: FieldOrigins,
    out: list[str],
) -> None:
    """Append the lines of the mapping or list ``value`` (at location ``at``) to ``out``;
    ``parent`` is the file its enclosing key came from (a key from another is marked)."""
    pad = " " * indent
    entries: list[tuple[tuple[str | int, ...], str, Any]]
    if isinstance(value, dict):
        entries = [
            ((*at, key if isinstance(key, str) else str(key)), f"{_scalar(key)}:", item)
            for key, item in value.items()
        ]
    else:
        entries = [((*at, k), "-", item) for k, item in enumerate(value)]
    for here, head, item in entries:
        origin = origins.get(here)
        source, note = parent, ""
        if origin is not None and origin.source != parent:
            source, note = origin.source, f"  # from {Path(origin.source).name}:{origin.line}"
        if _is_block(item):
            out.append(f"{pad}{head}{note}")
            _render(item, here, indent + 2, source, origins, out)
        else:
            out.append(f"{pad}{head} {_scalar(item)}{note}")


def _export_icd(profile: Any, artifacts: Any, output: Path | None) -> int:
    """The ICD in the format of the output's suffix (Markdown to standard output)."""
    import shutil
    import subprocess
    import tempfile

    from hilgw.errors import ConfigError
    from hilgw.profile.icd import build_icd
    from hilgw.profile.icd_render import (
        CHROMIUM,
        chromium_pdf_command,
        format_for,
        render_html,
        render_markdown,
    )

    fmt = "md" if output is None else format_for(output.suffix)
    if fmt is None:
        assert output is not None
        raise ConfigError(
            f"export-icd writes .md, .html or .pdf, not '{output.suffix or output.name}'",
            field="--output",
        )
    icd = build_icd(profile, artifacts)
    if fmt == "md":
        _emit(render_markdown(icd), output)
        return 0
    if fmt == "html":
        _emit(render_html(icd), output)
        return 0
    assert output is not None
    chromium = CHROMIUM if Path(CHROMIUM).exists() else shutil.which("chromium")
    if chromium is None:
        print(
            f"export-icd: a .pdf needs headless Chromium ({CHROMIUM}), which is not "
            "installed here; write .html and print it, or install chromium",
            file=sys.stderr,
        )
        return 2
    with tempfile.TemporaryDirectory(prefix="hilgw-icd-") as tmp:
        page = Path(tmp) / "icd.html"
        page.write_text(render_html(icd), encoding="utf-8")
        pdf = Path(tmp) / "icd.pdf"
        command = chromium_pdf_command(page, pdf, chromium)
        command.insert(1, f"--user-data-dir={Path(tmp) / 'profile'}")
        done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
        if done.returncode != 0 or not pdf.exists():
            print(
                f"export-icd: chromium failed ({done.returncode}): {done.stderr.strip()[-500:]}",
                file=sys.stderr,
            )
            return 2
        output.write_bytes(pdf.read_bytes())
    print(f"wrote {output}", file=sys.stderr)
    return 0


def _zenoh_json(args: argparse.Namespace) -> bool:
    if args.format is not None:
        return bool(args.format == "json")
    return args.output is not None and args.output.suffix.lower() == ".json"


def _import_model(args: argparse.Namespace, profile: Any) -> int:
    from hilgw.profile.loader import validate
    from hilgw.profile.model_files import read_load_csv, read_model_xml
    from hilgw.profile.schema import Profile

    data = profile.model_dump(mode="json")
    if args.load is not None:
        data["loading_device"] = read_load_csv(args.load).model_dump(mode="json")
        profile = validate(Profile, data, str(args.load))
    data["engine"] = read_model_xml(args.model, profile).model_dump(mode="json")
    validate(Profile, data, str(args.model))
    args.output.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    print(f"wrote {args.output}", file=sys.stderr)
    return 0
