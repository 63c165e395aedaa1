"""``hilgw identify``: eq. 7 coefficients and f1..f3 from step-load records.

Several records are fitted jointly (each from its own start); their columns may be
named and scaled as the bench wrote them (``--columns``, ``--columns-file``), and a
record with gaps is split into segments there.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hilgw.identification.field import FieldIdentification
    from hilgw.identification.identify import Identification


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "identify", help="identify the engine model from step-load records (paper §4.1, §5)"
    )
    columns = (
        "time_s, a_diz_deg (or only a_di_deg), load_power_kw, g_f_kg_s, n_t_rpm, n_fr_rpm; "
        "several records are fitted jointly"
    )
    parser.add_argument("data", type=Path, nargs="+", metavar="DATA.csv", help=columns)
    parser.add_argument("--profile", default=None, metavar="P", help="prior profile (start)")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.yaml")
    parser.add_argument("--xml", type=Path, default=None, metavar="FILE.xml")
    parser.add_argument(
        "--columns",
        default=None,
        metavar="MAP",
        help="the records' own column names: a_diz_deg=ALPHA_CMD,n_t_rpm=NT[1/min],... "
        "(a unit in brackets is converted)",
    )
    parser.add_argument(
        "--columns-file",
        type=Path,
        default=None,
        metavar="MAP.yaml",
        help="canonical name -> the record's column, or {column: NAME, unit: UNIT}",
    )
    parser.add_argument(
        "--rate-term",
        choices=("auto", "fit", "hold"),
        default="auto",
        help="fit K_N and T_N (eq. 7): when the records have load pulses at a held angle "
        "(auto), always, never",
    )
    parser.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="FILE.yaml",
        help="the identifiability report: each parameter's estimate, 95 %% interval and "
        "verdict, Theil's C_T and its decomposition per output beside Table 3",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import yaml

    from hilgw.files import check_output_file
    from hilgw.identification.field import FIELD_REQUIRED, identify_field
    from hilgw.identification.identify import identify
    from hilgw.identification.records import (
        LOAD,
        ColumnMap,
        parse_columns_option,
        read_column_map,
        read_records,
    )
    from hilgw.identification.report import report_data, report_lines
    from hilgw.profile.loader import load_profile
    from hilgw.profile.model_files import model_xml

    check_output_file(args.out, "--out")
    for option, path in (("--xml", args.xml), ("--report", args.report)):
        if path is not None:
            check_output_file(path, option)
    mapping = ColumnMap()
    if args.columns_file is not None:
        mapping = read_column_map(args.columns_file)
    if args.columns is not None:
        mapping = mapping.merged(parse_columns_option(args.columns))
    prior = load_profile(args.profile)
    result: Identification | FieldIdentification
    if prior.engine.model == "field":  # eq. 8: the compressor load folded into f4
        segments = read_records(list(args.data), FIELD_REQUIRED, mapping)
        result = identify_field(segments, prior)
    else:
        required = ("time_s", LOAD, "g_f_kg_s", "n_t_rpm", "n_fr_rpm")
        segments = read_records(list(args.data), required, mapping)
        result = identify(segments, prior, rate_term=args.rate_term)
    data = result.profile.model_dump(mode="json")
    args.out.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    if args.xml is not None:
        args.xml.write_text(model_xml(result.profile), encoding="utf-8")
    print(
        f"{len(args.data)} record(s), {result.segments} segment(s), {result.gaps} gap(s); "
        f"{len(result.steady_points)} steady points; identified in {result.wall_s:.2f} s"
    )
    for line in report_lines(result.estimates, result.adequacy):
        print(line)
    for note in result.notes:
        print(f"note: {note}")
    if args.report is not None:
        report = report_data(result.estimates, result.adequacy, result.notes)
        args.report.write_text(yaml.safe_dump(report, sort_keys=False), encoding="utf-8")
    written = [str(p) for p in (args.out, args.xml, args.report) if p is not None]
    print("wrote " + ", ".join(written))
    return 0
