"""docs/benchmarks.rst quotes measurements only: every table names the script in benchmarks/
that measured it, the generated section is exactly what benchmarks/bench_study.py renders
from its results file, and the hand-written prose quotes no times or sizes of its own."""

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "benchmarks.rst"
BENCHMARKS = ROOT / "benchmarks"


def _bench_study():
    spec = importlib.util.spec_from_file_location("bench_study", BENCHMARKS / "bench_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tables(text):
    """(title, rows) of every list-table: rows as lists of cell texts."""
    tables = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"\.\. list-table::\s*(.*)", lines[i])
        if not m:
            i += 1
            continue
        title, rows, i = m.group(1), [], i + 1
        while i < len(lines) and (lines[i].startswith("   ") or not lines[i].strip()):
            line = lines[i]
            if line.startswith("   * - "):
                rows.append([line[len("   * - "):]])
            elif line.startswith("     - "):
                rows[-1].append(line[len("     - "):])
            elif line.startswith("       ") and rows:
                rows[-1][-1] += " " + line.strip()
            i += 1
        tables.append((title, rows))
    return tables


def _scripts_named(text):
    return set(re.findall(r"``(?:benchmarks/)?(bench_\w+\.py)``", text))


def _prose(text):
    """The page without its tables, includes, code blocks and literals."""
    out, skip = [], False
    for line in text.splitlines():
        if re.match(r"\.\. (list-table|code-block|include|figure)::", line):
            skip = True
            continue
        if skip and (line.startswith(" ") or not line.strip()):
            continue
        skip = False
        out.append(line)
    return re.sub(r"``[^`]*``", "", "\n".join(out))


def test_every_table_names_an_existing_script():
    text = PAGE.read_text()
    generated = (ROOT / "docs" / "_bench" / "bench_study.inc").read_text()
    tables = _tables(text) + _tables(generated)
    assert len(tables) >= 5
    for title, rows in tables:
        named = _scripts_named(title)
        if not named:  # "script: named in each row": the last column names it
            assert "named in each row" in title, title
            header, *body = rows
            assert header[-1] == "script", title
            for row in body:
                assert _scripts_named(row[-1]), row
                named |= _scripts_named(row[-1])
        for script in named:
            assert (BENCHMARKS / script).is_file(), script


def test_generated_section_is_the_scripts_rendering():
    """The include (and the figure) are bench_study.py's rendering of its results file:
    regenerate with ``python benchmarks/bench_study.py --render``."""
    bench = _bench_study()
    doc = json.loads(bench.RESULTS.read_text())
    assert doc["generated_by"] == "benchmarks/bench_study.py"
    assert bench.INCLUDE.read_text() == bench.render(doc)
    assert bench.FIGURE.is_file() and bench.FIGURE.stat().st_size > 10_000
    assert f".. include:: {bench.INCLUDE.relative_to(PAGE.parent).as_posix()}" in \
        PAGE.read_text()


def test_the_measurement_covers_the_issue():
    """Side by side in pairs, the phases, the comparison of results and model, and the
    scaling series: runs 100/1000/10000, modes 10/20/30, rates 2/10/20 kHz, jobs 1/2."""
    doc = json.loads(_bench_study().RESULTS.read_text())
    assert len(doc["side_by_side"]) >= 3 and len(doc["phases"]) == len(doc["side_by_side"])
    assert doc["command"] == "smartbeam montecarlo --runs 1000 --jobs 2"
    points = {(p["runs"], p["jobs"], p["modes"], p["rate"]) for p in doc["scaling"]}
    for runs in (100, 1000, 10_000):
        assert (runs, 2, 10, 10_000.0) in points
    for modes in (10, 20, 30):
        assert (1000, 2, modes, 20_000.0) in points
    for rate in (2000.0, 10_000.0, 20_000.0):
        assert (1000, 2, 10, rate) in points
    assert (1000, 1, 10, 10_000.0) in points
    assert doc["accuracy"]["study"]["runs"] == 1000


@pytest.mark.parametrize("unit", ["s", "ms", "us", "ns", "MiB", "GiB", "KiB"])
def test_prose_quotes_no_measurement_of_its_own(unit):
    """Times and sizes appear in the tables and the generated section only."""
    found = re.findall(rf"\b\d+(?:\.\d+)?(?:e-?\d+)?\s?{unit}\b", _prose(PAGE.read_text()))
    assert not found, found


def test_prose_check_is_not_vacuous():
    assert re.findall(r"\b\d+(?:\.\d+)?\s?ms\b", _prose("It takes 4.5 ms.\n"))
    assert not _prose(".. list-table:: x\n   * - 4 ms\n").strip()
