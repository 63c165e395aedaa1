"""``hilgw protocol``: the signed-off form of a real run, read back from the PDF and HTML.

The run folder is made by ``hilgw simulate`` (the 45 s quick tour), with
``hilgw compare --json`` of a second run at another ambient written into it, so the
Theil table has figures that are not zero. The PDF is read back with pdftotext and
rendered with pdftoppm into ``artifacts/protocol/`` for a person to look at.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from hilgw.cli import main

ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts" / "protocol"
OPERATOR = "Ada Operator"
SERIAL = "GT-12-0042"


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A quick-tour run with a comparison against the same program at 25 °C."""
    root = tmp_path_factory.mktemp("protocol")
    run, other = root / "run", root / "other"
    assert main(["simulate", "--scenario", "quick-tour", "--out", str(run), "--quiet"]) == 0
    warmer = ["simulate", "--scenario", "quick-tour", "--out", str(other), "--ambient-c", "25"]
    assert main([*warmer, "--quiet"]) in (0, 1)  # a warmer day may miss a band: no matter
    compared = ["compare", str(run / "run.csv"), str(other / "run.csv")]
    assert main([*compared, "--json", str(run / "compare.json")]) == 0
    return run


@pytest.fixture(scope="module")
def pdf_text(run_folder: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("pdf") / "protocol.pdf"
    argv = ["protocol", str(run_folder), "-o", str(out), "--operator", OPERATOR]
    assert main([*argv, "--serial", SERIAL]) == 0
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    for old in ARTIFACTS.glob("page-*.png"):
        old.unlink()
    shutil.copy(out, ARTIFACTS / "protocol.pdf")
    subprocess.run(
        ["pdftoppm", "-png", "-r", "60", str(out), str(ARTIFACTS / "page")], check=True, timeout=60
    )
    pages = sorted(ARTIFACTS.glob("page-*.png"))
    assert len(pages) >= 3  # text, cyclogram, transients
    assert all(page.stat().st_size > 5_000 for page in pages)  # drawn, not blank
    done = subprocess.run(
        ["pdftotext", "-layout", str(out), "-"], capture_output=True, text=True, check=True
    )
    return done.stdout


@pytest.fixture(scope="module")
def html_text(run_folder: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("html") / "protocol.html"
    argv = ["protocol", str(run_folder), "-o", str(out), "--operator", OPERATOR]
    assert main([*argv, "--serial", SERIAL]) == 0
    shutil.copy(out, ARTIFACTS / "protocol.html")
    return out.read_text(encoding="utf-8")


def _expected(run_folder: Path) -> tuple[list[tuple[str, str]], list[float]]:
    """(mode, verdict) from summary.json and the C_T values (%) from compare.json."""
    summary = json.loads((run_folder / "summary.json").read_text())
    modes = [
        (m["name"], ("pass" if m["passed"] else "FAIL") if m["checked"] else "not judged")
        for m in summary["modes"]
    ]
    compare = json.loads((run_folder / "compare.json").read_text())
    return modes, [c["theil_u_pct"] for c in compare["channels"]]


def test_the_pdf_has_every_mode_with_its_verdict_the_header_and_the_theil_table(
    run_folder: Path, pdf_text: str
) -> None:
    modes, theil = _expected(run_folder)
    assert len(modes) == 5
    lines = pdf_text.splitlines()
    for name, verdict in modes:
        # the mode's first row in the program table carries its first verdict
        row = next(line for line in lines if re.match(rf"\s*{re.escape(name)}\s{{2,}}\S", line))
        assert verdict in row, row
    for field in ("Bench", "Engine serial", "Ambient", "Operator", "Software", "Profile"):
        assert re.search(rf"^\s*{field}\s", pdf_text, re.M), field
    assert "GPU 12 MW engine on a hydraulic brake (gpu12-hb)" in pdf_text
    assert SERIAL in pdf_text and OPERATOR in pdf_text
    assert "15.0 °C" in pdf_text
    assert re.search(r"sha256 [0-9a-f]{16}", pdf_text)
    assert "Result: PASSED" in pdf_text
    table3 = next(line for line in lines if "against" in line and "run.csv" in line)
    assert [f"{value:.3f}" for value in theil] == table3.split()[-3:]
    assert any(value > 0.0 for value in theil)  # a comparison of two different runs
    for head in ("C_T(n_T) %", "C_T(n_FR) %", "C_T(G_F) %"):
        assert head in pdf_text
    for block in ("Signatures", "Tested by", "Checked by", "Approved by", "Date", "Signature"):
        assert block in pdf_text
    assert "step 3: maximum mode 13 MW" in pdf_text  # the events
    assert "Fig. 11: torque against speed in the test modes" in pdf_text


def test_the_html_says_the_same_and_embeds_its_plots(run_folder: Path, html_text: str) -> None:
    modes, theil = _expected(run_folder)
    for name, verdict in modes:
        row = re.search(rf"<tr><td>{re.escape(name)}</td>.*?</tr>", html_text)
        assert row is not None and verdict in row.group(0), name
    for value in theil:
        assert f"<td>{value:.3f}</td>" in html_text
    for text in (OPERATOR, SERIAL, "Engine serial", "Tested by", "Checked by", "Approved by"):
        assert text in html_text
    assert "@page { size: A4" in html_text
    plots = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html_text)
    assert len(plots) >= 2
    assert 'src="http' not in html_text and "<link" not in html_text  # self-contained


def test_a_folder_without_report_json_is_refused_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "summary.json").write_text("{}")
    assert main(["protocol", str(tmp_path), "-o", str(tmp_path / "p.pdf")]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "report.json") in err and "no report.json" in err
    assert not (tmp_path / "p.pdf").exists()


def test_a_corrupt_summary_is_refused_naming_the_file(
    run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "run"
    shutil.copytree(run_folder, broken)
    (broken / "summary.json").write_text('{"modes": [')
    assert main(["protocol", str(broken), "-o", str(tmp_path / "p.html")]) == 2
    err = capsys.readouterr().err
    assert f"{broken / 'summary.json'}: not JSON" in err
    assert not (tmp_path / "p.html").exists()


def test_an_output_that_is_neither_pdf_nor_html_is_refused(
    run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["protocol", str(run_folder), "-o", str(tmp_path / "p.docx")]) == 2
    assert ".pdf or .html" in capsys.readouterr().err


def test_a_trip_appears_with_the_verdict(tmp_path: Path) -> None:
    """The brake-off load rejection (a command, not an injected fault): the overspeed trip."""
    run = tmp_path / "run"
    assert main(["simulate", "--scenario", "load-rejection-brake-off", "--out", str(run)]) in (0, 1)
    report = json.loads((run / "report.json").read_text())
    trips = [e["text"] for e in report["timeline"] if e["kind"] == "protection"]
    assert trips and not report["faults"]
    out = tmp_path / "protocol.pdf"
    assert main(["protocol", str(run), "-o", str(out)]) == 0
    text = subprocess.run(
        ["pdftotext", str(out), "-"], capture_output=True, text=True, check=True
    ).stdout
    flat = " ".join(text.split())  # table cells wrap inside their column
    assert "Trips and protection actions" in flat
    assert "Injected faults" not in flat  # the table is there only when faults were
    assert " ".join(trips[0].split()[:3]) in flat  # "TRIP ft_overspeed: 1"
    assert f"Result: {'PASSED' if report['passed'] else 'FAILED'}" in flat


def test_injected_faults_appear_with_their_windows(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert main(["simulate", "--scenario", "sensor-faults", "--out", str(run), "--quiet"]) in (0, 1)
    faults = json.loads((run / "report.json").read_text())["faults"]
    assert faults
    out = tmp_path / "protocol.html"
    assert main(["protocol", str(run), "-o", str(out)]) == 0
    html = out.read_text(encoding="utf-8")
    table = html[html.index("<h2>Injected faults</h2>") :].split("</table>")[0]
    for fault in faults:
        assert f"<td>{fault['id']}</td>" in table and f"{fault['start_s']:.2f} s" in table


def _edited_copy(run_folder: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(run_folder, copy)
    return copy


def test_a_corrupt_comparison_is_refused_naming_the_file(
    run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = _edited_copy(run_folder, tmp_path)
    (copy / "compare.json").write_text('{"channels": 3}')
    assert main(["protocol", str(copy), "-o", str(tmp_path / "p.pdf")]) == 2
    assert f"{copy / 'compare.json'}: no 'channels' list" in capsys.readouterr().err


def test_a_mode_without_its_statistics_is_refused_not_a_traceback(
    run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = _edited_copy(run_folder, tmp_path)
    summary = json.loads((copy / "summary.json").read_text())
    del summary["modes"][0]["speed_rpm"]["mean"]
    (copy / "summary.json").write_text(json.dumps(summary))
    assert main(["protocol", str(copy), "-o", str(tmp_path / "p.html")]) == 2
    err = capsys.readouterr().err
    assert "summary.json" in err and "not as hilgw writes it" in err and "mean" in err


def test_names_from_the_run_are_text_in_both_formats(run_folder: Path, tmp_path: Path) -> None:
    """Markup in HTML is escaped; two dollar signs in the PDF are not a formula."""
    copy = _edited_copy(run_folder, tmp_path)
    report = json.loads((copy / "report.json").read_text())
    report["scenario"] = "<b>tour</b> & co"
    report["timeline"].append({"t_s": 44.0, "kind": "mark", "text": "costs $5 or $6 a go"})
    (copy / "report.json").write_text(json.dumps(report))
    html_out, pdf_out = tmp_path / "p.html", tmp_path / "p.pdf"
    assert main(["protocol", str(copy), "-o", str(html_out)]) == 0
    assert main(["protocol", str(copy), "-o", str(pdf_out)]) == 0
    html = html_out.read_text(encoding="utf-8")
    assert "&lt;b&gt;tour&lt;/b&gt; &amp; co" in html and "<b>tour" not in html
    text = subprocess.run(
        ["pdftotext", str(pdf_out), "-"], capture_output=True, text=True, check=True
    ).stdout
    assert "costs $5 or $6 a go" in text and "<b>tour</b> & co" in text


def test_a_catalog_id_brings_the_profile_hash_and_start_of_the_run(
    run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """RUN given as the id ``hilgw runs list`` shows: the folder, the profile the run ran
    with (its hash as the catalog stored it) and its start come from the catalog."""
    capsys.readouterr()
    assert main(["runs", "list", "--json"]) == 0
    runs = json.loads(capsys.readouterr().out)
    mine = [r for r in runs if str(run_folder) in json.dumps(r)]
    if not mine:  # the list shows summaries: find the run by its folder in the records
        for r in runs:
            assert main(["runs", "show", r["id"], "--json"]) == 0
            if str(run_folder) in capsys.readouterr().out:
                mine = [r]
                break
    assert mine, "the simulate run is in the session's catalog"
    run_id = mine[0]["id"]
    assert main(["runs", "show", run_id, "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    out = tmp_path / "from-catalog.pdf"
    assert main(["protocol", run_id[:8], "-o", str(out)]) == 0
    text = subprocess.run(
        ["pdftotext", "-layout", str(out), "-"], capture_output=True, text=True, check=True
    ).stdout
    assert f"run {run_id} (catalog), sha256 {record['profile_hash'][:16]}" in text
    assert "(started, from the run catalog)" in text
    assert main(["protocol", "0123456789abcdef", "-o", str(tmp_path / "x.pdf")]) == 2
