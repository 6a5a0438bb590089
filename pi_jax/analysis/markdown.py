"""Markdown pipe tables, the one layout every report file uses."""

from __future__ import annotations

from collections.abc import Sequence


def table_lines(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """`| a | b |` lines: the header, its `| --- |` rule, then one line per row; an empty
    cell is shown as "–"."""
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return lines + ["| " + " | ".join(cell or "–" for cell in row) + " |" for row in rows]
