"""agents.paper.report.update_page: the generated block of docs/reproduction.md."""

from __future__ import annotations

from agents.paper.report import PAGE_END, PAGE_START, update_page


def test_the_block_is_replaced_and_links_are_relative_to_the_page(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    page = docs / "reproduction.md"
    page.write_text(f"# Reproduction\n\nkept\n\n{PAGE_START}\nold\n{PAGE_END}\n\nafter\n")
    update_page("Verdicts.\n\nPer-cell numbers: dropped", docs / "paper", page)
    s = page.read_text()
    assert s.startswith("# Reproduction\n\nkept\n\n") and s.endswith("\n\nafter\n")
    assert "old" not in s and "dropped" not in s
    assert "[paper/results.md](paper/results.md)" in s
    assert "](paper/" in s.split(PAGE_START)[1]
    update_page("Again.\n", tmp_path / "results", page)  # a folder beside docs/
    assert "[../results/results.md](../results/results.md)" in page.read_text()
    assert page.read_text().count(PAGE_START) == 1


def test_a_page_without_markers_gets_the_block_appended(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# P\n")
    update_page("V.\n", tmp_path / "out", page)
    s = page.read_text()
    assert s.startswith("# P\n") and s.rstrip().endswith(PAGE_END) and "](out/results.md)" in s
