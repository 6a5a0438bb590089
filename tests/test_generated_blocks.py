"""Generated blocks: a document's results are its report's files, copied, never typed."""

import pathlib
import re

import pytest

from pi_jax.analysis import generated_blocks
from pi_jax.errors import UserError

ROOT = pathlib.Path(__file__).resolve().parent.parent

DOCUMENT = """# Results

<!-- generated from out/table1.md -->
old table
<!-- end generated -->

Prose stays.

<!-- generated from other/aggregate.md -->
other block
<!-- end generated -->
"""


@pytest.fixture
def document(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "table1.md").write_text("| task | pi |\n| --- | --- |\n| hopper | 1 |\n")
    path = tmp_path / "README.md"
    path.write_text(DOCUMENT)
    return path


def test_refresh_rewrites_only_the_blocks_of_the_given_files(document):
    source = document.parent / "out" / "table1.md"
    assert generated_blocks.stale_blocks(document) == ["out/table1.md", "other/aggregate.md"]
    assert generated_blocks.refresh(document, {source}) == ["out/table1.md"]
    assert document.read_text() == DOCUMENT.replace("old table\n", source.read_text())
    assert generated_blocks.stale_blocks(document) == ["other/aggregate.md"]  # its file does not exist
    assert generated_blocks.blocks(document.read_text()) == ["out/table1.md", "other/aggregate.md"]


def test_refresh_adds_a_missing_final_newline(document):
    source = document.parent / "out" / "table1.md"
    source.write_text("no newline")
    generated_blocks.refresh(document, {source})
    assert "<!-- generated from out/table1.md -->\nno newline\n<!-- end generated -->" in document.read_text()
    assert "out/table1.md" not in generated_blocks.stale_blocks(document)


def test_a_missing_source_or_block_is_refused_and_nothing_is_written(document):
    with pytest.raises(UserError, match="names other/aggregate.md, which does not exist"):
        generated_blocks.refresh(document)
    assert document.read_text() == DOCUMENT
    with pytest.raises(UserError, match="no '<!-- generated from ... -->' block for"):
        generated_blocks.refresh(document, {document.parent / "elsewhere.md"})
    with pytest.raises(UserError, match="no such file"):
        generated_blocks.refresh(document.parent / "missing.md")


@pytest.mark.parametrize(
    ("document", "shown"),
    [
        ("README.md", ["docs/gym/table1.md"]),
        (
            "docs/results.md",
            [
                "gym/table1.md",
                "gym/peers.md",
                "gym/aggregate.md",
                "presets/aggregate.md",
                "presets/branches.md",
                "balanced_ablations/aggregate.md",
                "gym_ablations/table1.md",
                "gym_ablations/aggregate.md",
                "gym_ablations/branches.md",
                "table1/table1.md",
                "table1/aggregate.md",
                "acktr/table1.md",
                "acktr_gym/learners.md",
                "ablations/table1.md",
            ],
        ),
        ("docs/gymnasium-tasks.md", [f"results/bench-2026-12-{day}-gymnasium/bench.md" for day in (18, 19)]),
        ("docs/acktr.md", ["results/bench-2026-12-19-acktr/bench.md"]),
    ],
)
def test_the_documents_show_the_committed_reports(document, shown):
    """Regenerate with `make results` when this fails."""
    path = ROOT / document
    assert set(shown) <= set(generated_blocks.blocks(path.read_text()))
    assert generated_blocks.stale_blocks(path) == []


INTERVAL = re.compile(r"\d+\.\d+ \[-?\d+\.\d+, -?\d+\.\d+\]")
"""An estimate with its confidence interval as the reports write it: 0.43 [0.30, 0.57]."""


def typed_intervals(document: str) -> list[str]:
    """The estimates with intervals that `document` gives in its prose, outside its generated blocks."""
    return INTERVAL.findall(generated_blocks.BLOCK.sub("", document))


def test_typed_intervals_are_found_outside_the_generated_blocks_only():
    document = "P is 0.43 [0.30, 0.57].\n<!-- generated from a.md -->\n| 0.50 [0.40, 0.60] |\n<!-- end generated -->\n"
    assert typed_intervals(document) == ["0.43 [0.30, 0.57]"]


@pytest.mark.parametrize("document", ["README.md", *(f"docs/{p.name}" for p in sorted((ROOT / "docs").glob("*.md")))])
def test_no_estimate_with_an_interval_is_typed_by_hand(document):
    """Probabilities of improvement and aggregates come from the reports' generated blocks, where
    `make results` keeps them current; prose that types one by hand goes stale."""
    assert typed_intervals((ROOT / document).read_text()) == []
