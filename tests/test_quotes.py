"""Numbers quoted in the docs are the results data's (marl_uav.results.quotes, issue 41)."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from marl_uav.results import leaderboard as lb
from marl_uav.results import quotes, tables

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "docs" / "results"
# Sections that state no result, so their decimals are the model's constants, set-up steps
# or config values: (page, heading; "" for the text above the first heading). Every other
# section's decimals are quotes, leaderboard blocks or table blocks.
NOT_RESULTS = {
    ("docs/MODEL.md", ""): "the specification's constants",
    ("docs/MODEL.md", "## One time slot (length `tau = 1` s), in this order"): "its equations",
    (
        "docs/MODEL.md",
        "## Config keys (the `scenario` group; also keyword overrides of `parallel_env`)",
    ): "defaults",
    ("docs/scenarios.md", "## Scenario presets and keys"): "the presets' values",
    ("docs/guide.md", "## Install"): "versions",
    ("README.md", "## Two commands"): "versions and the quickstart's budget",
    ("README.md", ""): "the paper's arXiv id and the model's BS distance",
    ("docs/index.md", ""): "the paper's arXiv id and the model's BS distance",
    ("docs/decisions.md", ""): "MODEL.md's reference figures, which the tests reproduce",
}


def sections(text: str) -> dict[str, str]:
    """The page's sections by heading (``""`` above the first ``## ``), code blocks out."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    parts = re.split(r"\n(?=## )", "\n" + text)
    out = {"": parts[0]}
    for part in parts[1:]:
        heading, _, body = part.partition("\n")
        out[heading] = body
    return out


def _unquoted(text: str) -> str:
    """``text`` without quotes, leaderboard and table blocks, code, links' targets and
    targets (``<= 2.45``: a goal set beforehand, not a result)."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)  # a config value or a command, not a result
    text = re.sub(r"[<>]= ?-?\d+(?:\.\d+)?(?: ?%|x\b)?", "", text)
    text = text.replace("95 %", "")  # the intervals' level
    text = re.sub(re.escape("<!-- leaderboard:") + r".*?" + re.escape(lb.END), "", text, flags=re.S)
    text = tables.BLOCK.sub("", text)
    text = quotes.QUOTE.sub("", text)
    return re.sub(r"\]\([^)]*\)", "]", text)


def hand_numbers(page: Path) -> dict[str, list[str]]:
    """The decimals, percentages and ratios (``12 %``, ``3x``) written by hand in each
    result-stating section of ``page``."""
    name = page.relative_to(REPO).as_posix()
    found = {}
    for heading, body in sections(page.read_text()).items():
        if (name, heading) in NOT_RESULTS:
            continue
        numbers = re.findall(r"(?<![\w.])\d+(?:\.\d+|(?: ?%|x\b))", _unquoted(body))
        if numbers:
            found[heading or "(top)"] = numbers
    return found


@pytest.fixture(scope="module")
def cell():
    return quotes.lookup(RESULTS)


def test_every_quoted_number_is_its_cell(cell):
    """Each quote in README.md and docs/*.md shows its cell at the digits it shows."""
    found = 0
    for page in quotes.pages(REPO):
        text = page.read_text()
        found += len(quotes.QUOTE.findall(text))
        assert quotes.stale(text, cell) == [], f"{page.name}: rerun marl_uav.results.leaderboard"
        assert quotes.refresh(text, cell) == text
    assert found > 50  # the comparison's prose is quoted


@pytest.mark.parametrize("page", quotes.pages(REPO), ids=lambda p: p.name)
def test_no_section_states_a_number_by_hand(page):
    assert hand_numbers(page) == {}, "quote them ({{KEY|DIGITS}}) or write a table block"


def test_every_listed_exemption_is_a_section_and_has_decimals():
    for page, heading in NOT_RESULTS:
        text = sections((REPO / page).read_text())
        assert heading in text, f"{page}: no section {heading!r}"
        assert re.search(r"\d\.\d", _unquoted(text[heading])), f"{page} {heading}: not needed"


def test_every_table_block_is_what_its_data_gives():
    found = 0
    for page in quotes.pages(REPO):
        text = page.read_text()
        found += len(tables.BLOCK.findall(text))
        assert tables.stale(text, RESULTS) == [], f"{page.name}: rerun marl_uav.results.quotes"
    assert found > 0


def _tiny_results(tmp_path: Path, aoi: float) -> Path:
    pd.DataFrame([{"name": "greedy", "paper_aoi": aoi, "frames": 12345.0}]).to_csv(
        tmp_path / "leaderboard.csv", index=False
    )
    pd.DataFrame([{"name": "greedy", "seed": 2, "paper_aoi": aoi + 1}]).to_csv(
        tmp_path / quotes.SEEDS, index=False
    )
    (tmp_path / "bench").mkdir(exist_ok=True)
    (tmp_path / "bench" / "cost.json").write_text('{"ms_per_slot": {"greedy": 0.25}}')
    pd.DataFrame({"frames": [0, 4800], "time_avg_aoi": [9.5, aoi]}).to_csv(
        tmp_path / "bench" / "metrics.csv", index=False
    )
    return tmp_path


def test_refresh_rewrites_a_changed_cell_at_the_digits_shown(tmp_path):
    page = (
        "greedy <!-- q:greedy.paper_aoi -->4.03<!-- /q --> AoI, seed 2 "
        "<!-- q:greedy@2.paper_aoi -->5.0<!-- /q -->, "
        "<!-- q:greedy.frames -->12,345<!-- /q --> frames, "
        "<!-- q:bench/cost.json#ms_per_slot.greedy -->0.25<!-- /q --> ms, at 4,800 frames "
        "<!-- q:bench/metrics.csv?frames=4800#time_avg_aoi -->4.0<!-- /q -->"
    )
    cell = quotes.lookup(_tiny_results(tmp_path, 4.03))
    assert quotes.stale(page, cell) == []
    cell = quotes.lookup(_tiny_results(tmp_path, 3.987))
    assert quotes.stale(page, cell) == ["greedy.paper_aoi: 4.03 != 3.99"]  # seed 2: 4.99 -> 5.0
    new = quotes.refresh(page, cell)
    assert "<!-- q:greedy.paper_aoi -->3.99<!-- /q -->" in new
    assert "<!-- q:greedy.frames -->12,345<!-- /q -->" in new
    assert quotes.stale(new, cell) == []


def test_bind_writes_templates_as_quotes(tmp_path):
    _tiny_results(tmp_path, 4.0312)
    page = tmp_path / "page.md"
    page.write_text("greedy {{greedy.paper_aoi|2}} and {{ greedy@2.paper_aoi |1}}\n")
    assert quotes.main([str(page), "--results", str(tmp_path)]) == 0
    assert page.read_text() == (
        "greedy <!-- q:greedy.paper_aoi -->4.03<!-- /q --> and "
        "<!-- q:greedy@2.paper_aoi -->5.0<!-- /q -->\n"
    )


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("nosuch.paper_aoi", "no row 'nosuch'"),
        ("greedy.nosuch", "no column 'nosuch'"),
        ("greedy@7.paper_aoi", "no row seed 7 of 'greedy'"),
        ("bench/none.json#a", "no file bench/none.json"),
        ("bench/cost.json#ms_per_slot.sac", "has no 'ms_per_slot.sac'"),
        ("bench/metrics.csv?frames=7#time_avg_aoi", "0 rows of bench/metrics.csv have frames=7"),
        ("bench/metrics.csv?step=0#time_avg_aoi", "has no column 'step'"),
    ],
)
def test_an_unknown_key_is_named(tmp_path, key, message):
    cell = quotes.lookup(_tiny_results(tmp_path, 4.0))
    with pytest.raises(quotes.QuoteError, match=re.escape(message)) as error:
        quotes.refresh(f"<!-- q:{key} -->1.0<!-- /q -->", cell)
    assert key in str(error.value)


def test_a_pages_own_rows_block_is_those_rows_and_a_bad_one_is_named():
    table, pairs = lb.read_leaderboard(RESULTS)
    rows = lb.block("rows=greedy,mppi", table, pairs).splitlines()[2:]
    assert [r.split(" | ")[1] for r in rows] == ["MPPI 256x30x3", "greedy"]  # leaderboard order
    with pytest.raises(ValueError, match="no row nosuch"):
        lb.block("rows=greedy,nosuch", table, pairs)
    with pytest.raises(ValueError, match="leaderboard:bogus: not one of short, full, comparison"):
        lb.block("bogus", table, pairs)


def test_a_table_block_is_written_by_the_function_it_names(tmp_path):
    results = _tiny_results(tmp_path, 4.0)
    pd.DataFrame(
        {"method": ["greedy", "mppi", "greedy"], "n": [2, 2, 4], "aoi": [5.125, 3.0, 1.0]}
    ).to_csv(results / "cells.csv", index=False)
    writer = "marl_uav.results.tables:csv_table"
    page = (
        f"intro\n<!-- table:{writer} file=cells.csv columns=method,aoi where=n:2 "
        "headers=method,AoI_(slots) -->\nold\n<!-- /table -->\nend\n"
    )
    assert tables.stale(page, results) == [writer]
    new = tables.refresh(page, results)
    assert new.splitlines()[2:6] == [
        "| method | AoI (slots) |",
        "|---|---:|",
        "| greedy | 5.12 |",
        "| mppi | 3.00 |",
    ]
    assert new.endswith("<!-- /table -->\nend\n") and tables.stale(new, results) == []
    cell = quotes.lookup(results)  # a CSV row picked by two columns
    assert cell("cells.csv?method=greedy&n=4#aoi") == 1.0


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ("os:getcwd", "must be a marl_uav module's function"),
        ("marl_uav.results.tables:nosuch", "no such function"),
        ("marl_uav.results.tables:csv_table file=none.csv columns=a", "no file none.csv"),
        ("marl_uav.results.tables:csv_table file=cells.csv columns=x", "has no column x"),
        ("marl_uav.results.tables:csv_table file=cells.csv columns=n where=n:9", "no row"),
        ("marl_uav.results.tables:csv_table file=cells.csv bogus=1", "unexpected keyword"),
    ],
)
def test_a_bad_table_block_is_named(tmp_path, block, message):
    pd.DataFrame({"n": [1]}).to_csv(tmp_path / "cells.csv", index=False)
    with pytest.raises(tables.TableError, match=re.escape(message)):
        tables.refresh(f"<!-- table:{block} -->\n<!-- /table -->\n", tmp_path)


def derived_for_test(results: Path) -> dict:
    """A derived-figures function for the test below (what a page module's ``derived`` is)."""
    aoi = pd.read_csv(results / "leaderboard.csv")["paper_aoi"]
    return {"greedy": {"twice": 2 * float(aoi.iloc[0])}}


def test_a_derived_figure_is_quoted_from_the_function_that_computes_it(tmp_path, monkeypatch):
    import sys

    results = _tiny_results(tmp_path, 4.0312)
    monkeypatch.setitem(sys.modules, "marl_uav.test_derived", sys.modules[__name__])
    cell = quotes.lookup(results)
    assert cell("marl_uav.test_derived:derived_for_test#greedy.twice") == pytest.approx(8.0624)
    with pytest.raises(quotes.QuoteError, match="gives no 'greedy.half'"):
        cell("marl_uav.test_derived:derived_for_test#greedy.half")
    with pytest.raises(quotes.QuoteError, match="no such function"):
        cell("marl_uav.results.tables:nosuch#a")
