"""The result tables in the README and the docs say what the committed result files say.

The tables are written by hand from ``summary.csv`` (the comparison) and
``layouts_table.txt`` (the generalisation bench), so a re-run that updates the files but not
the prose would leave stale numbers. Each number in a table must equal the file's value to
the digits it shows.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
SUMMARY = REPO / "docs" / "results" / "standard" / "summary.csv"
LAYOUTS_TABLE = REPO / "docs" / "results" / "generalisation" / "layouts_table.txt"

# every row label of the comparison tables -> summary.csv's algorithm
LABELS = {
    "SAC-TLA": "sac_tla",
    "SAC + critic LN": "sac_critic_ln",
    "SAC": "sac",
    "TQC": "tqc",
    "TD3": "td3",
    "PPO (tuned)": "ppo",
    "greedy": "greedy",
    "static": "static",
    "random": "random",
    "SAC-TLA w/o window": "sac_tla_no_window",
    "SAC-TLA w/o layer norm": "sac_tla_no_layer_norm",
    "SAC-TLA w/o attention": "sac_tla_no_attention",
    "SAC-TLA, single-UAV transmission": "sac_tla_single_bf",
    "greedy, single-UAV transmission": "greedy_single_bf",
    "static, single-UAV transmission": "static_single_bf",
}
AOI_COLUMNS = ["time_avg_aoi", "time_avg_aoi_ci_low", "time_avg_aoi_ci_high"]  # mean [CI]
KINDS = ("training_layout", "unseen_layouts")  # the generalisation bench's two kinds
# a minus right after a digit is a range ("3.62-7.95"), not a sign
_NUMBER = re.compile(r"(?<![\d.])-?\d[\d,]*(?:\.\d+)?")


def table(markdown: str, header_starts: str) -> list[list[str]]:
    """The body rows (cells stripped) of the first Markdown table whose header row starts
    with ``header_starts`` (indented under a list item or not)."""
    lines = [line.strip() for line in markdown.splitlines()]
    for i, line in enumerate(lines):
        if line.startswith(header_starts) and i + 1 < len(lines) and lines[i + 1].startswith("|-"):
            rows = []
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    break
                rows.append([cell.strip() for cell in row.strip().strip("|").split("|")])
            return rows
    raise AssertionError(f"no table with the header {header_starts!r}")


def numbers(cell: str) -> list[str]:
    """The numbers written in ``cell``, as written (a backticked config is not a number)."""
    return _NUMBER.findall(re.sub(r"`[^`]*`", "", cell))


def shows(written: str, value: float) -> bool:
    """Whether ``written`` is ``value`` rounded to the digits it shows."""
    decimals = len(written.split(".")[1]) if "." in written else 0
    return abs(float(written.replace(",", "")) - value) <= 0.5 * 10**-decimals + 1e-9


def label_of(cell: str) -> str:
    """A row's method: its label without the backticked config in parentheses."""
    return re.sub(r"\s*\(`[^)]*\)$", "", cell).strip()


def test_number_matching_is_strict():
    assert numbers("5.14 [3.62, 7.95]") == ["5.14", "3.62", "7.95"]
    assert numbers("5.136 (3.623-7.951)") == ["5.136", "3.623", "7.951"]
    assert numbers("-93.7") == ["-93.7"]
    assert numbers("SAC-TLA w/o window (`model.window=1`)") == []
    assert shows("5.14", 5.1360) and shows("200,000", 200000.0) and shows("22.10", 22.097)
    assert not shows("5.13", 5.1360) and not shows("5.1", 5.2)
    assert label_of("SAC + critic LN (`sac_critic_ln`)") == "SAC + critic LN"


@pytest.fixture(scope="module")
def summary() -> pd.DataFrame:
    return pd.read_csv(SUMMARY).set_index("algorithm")


def _check_comparison_row(cells: list[str], row: pd.Series, columns: list[list[str]]) -> None:
    """``columns[j]``: the summary.csv columns the numbers of cell ``j`` are, in order."""
    for cell, names in zip(cells, columns, strict=True):
        written = numbers(cell)
        if written == [] and cell in ("-", ""):
            continue  # frames of a heuristic
        # a deterministic heuristic shows its mean once: its interval is that point
        assert len(written) in (len(names), 1), (cell, names)
        for text, name in zip(written, names, strict=False):
            assert shows(text, float(row[name])), f"{cell!r}: {text} is not {name}={row[name]}"


def test_generalisation_page_table_is_the_bench_table():
    bench = {r[0]: r for r in table(LAYOUTS_TABLE.read_text(encoding="utf-8"), "| method |")}
    markdown = (REPO / "docs" / "generalisation.md").read_text(encoding="utf-8")
    page = {r[0]: r for r in table(markdown, "| method | seeds | AoI, training layout")}
    assert page.keys() == bench.keys()
    for method, cells in page.items():
        # a single-entry reference shows "-" seeds where the bench prints 1
        assert cells[1] == bench[method][1] or (cells[1], bench[method][1]) == ("-", "1")
        assert cells[2:] == bench[method][2:], method


def test_generalisation_page_sizes_table_is_the_bench_output():
    """AoI at each SN count, training / unseen layouts: the set encoder's from the bench's
    tables (mean over seeds), the heuristics' and the planner's from their JSONs."""
    results = REPO / "docs" / "results" / "generalisation"
    markdown = (REPO / "docs" / "generalisation.md").read_text(encoding="utf-8")
    rows = table(markdown, "| SNs | SAC-TLA set | greedy | static | mppi")
    assert [r[0] for r in rows] == ["30", "60", "100"]
    for n_sn, set_cell, *cells in rows:
        suffix = "" if n_sn == "60" else f"_nsn{n_sn}"
        bench_table = LAYOUTS_TABLE if n_sn == "60" else results / f"sizes{suffix}_table.txt"
        set_row = next(
            r
            for r in table(bench_table.read_text(encoding="utf-8"), "| method |")
            if r[0].startswith("SAC-TLA set")
        )
        # the bench table's "mean +- std" cells, means only
        assert numbers(set_cell) == [numbers(set_row[2])[0], numbers(set_row[3])[0]], n_sn
        heuristics = json.loads((results / f"heuristics_paper{suffix}.json").read_text())
        planner = (
            heuristics
            if n_sn == "60"
            else json.loads((results / f"mppi_paper_nsn{n_sn}.json").read_text())
        )
        for cell, method in zip(cells, ["greedy", "static", "mppi"], strict=True):
            found = (planner if method == "mppi" else heuristics)[method]
            expected = [found[kind]["time_avg_aoi"] for kind in KINDS]
            written = numbers(cell)
            assert len(written) == 2 and all(map(shows, written, expected)), (n_sn, method, cell)
