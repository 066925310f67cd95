"""The markdown tables of the README and docs/ render: every row has as many cells as
the header, the delimiter row included (a generated table once had one cell too many)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def tables(text):
    """Each table as its list of rows: two or more consecutive lines starting with '|'
    (a lone one is prose that happens to open with an absolute value)."""
    current = []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        else:
            if len(current) > 1:
                yield current
            current = []


def cells(row):
    return row.strip().strip("|").count("|") + 1


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)
def test_every_table_row_has_the_header_s_cell_count(page):
    for rows in tables(page.read_text()):
        header = cells(rows[0])
        assert set(rows[1].replace("|", "").strip()) <= set("-: "), f"{page.name}: no delimiter row under {rows[0]!r}"
        for row in rows[1:]:
            assert cells(row) == header, f"{page.name}: {row!r} has {cells(row)} cells, the header {header}"
