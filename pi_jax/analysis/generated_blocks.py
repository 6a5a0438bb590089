"""Generated blocks in a markdown document: results are copied from files, never typed.

A block is

    <!-- generated from docs/table1/table1.md -->
    ...the file's text...
    <!-- end generated -->

and `refresh` replaces what lies between the two markers with the named file's current text
(the path is relative to the document's folder). `python -m pi_jax.report ... --readme README.md`
refreshes the blocks whose file it has just written; `stale_blocks` lets a test check that a
document shows what its files hold.
"""

from __future__ import annotations

import pathlib
import re

from pi_jax.errors import UserError

BLOCK = re.compile(r"(<!-- generated from (\S+) -->\n)(.*?)(<!-- end generated -->)", re.DOTALL)


def blocks(document: str) -> list[str]:
    """The source paths the document's generated blocks name, in order."""
    return [match.group(2) for match in BLOCK.finditer(document)]


def refresh(document_path: str | pathlib.Path, sources: set[pathlib.Path] | None = None) -> list[str]:
    """Rewrites each generated block of the document whose source is in `sources` (every
    block if None) with its source's text; returns the sources refreshed. Raises UserError,
    before writing anything, when a named source is missing or no block names any of `sources`."""
    path = pathlib.Path(document_path)
    if not path.is_file():
        raise UserError(f"--readme: no such file: {path}")
    document = path.read_text()
    folder = path.resolve().parent
    wanted = None if sources is None else {s.resolve() for s in sources}
    refreshed: list[str] = []

    def replace(match: re.Match) -> str:
        source = folder / match.group(2)
        if wanted is not None and source.resolve() not in wanted:
            return match.group(0)
        if not source.is_file():
            raise UserError(f"{path}: a generated block names {match.group(2)}, which does not exist")
        refreshed.append(match.group(2))
        return match.group(1) + _block_text(source) + match.group(4)

    updated = BLOCK.sub(replace, document)
    if not refreshed:
        names = ", ".join(sorted(str(s) for s in wanted or ())) or "any file"
        raise UserError(f"{path} has no '<!-- generated from ... -->' block for {names}")
    path.write_text(updated)
    return refreshed


def stale_blocks(document_path: str | pathlib.Path) -> list[str]:
    """The sources whose generated block in the document differs from the source's text."""
    path = pathlib.Path(document_path)
    folder = path.resolve().parent
    stale = []
    for match in BLOCK.finditer(path.read_text()):
        source = folder / match.group(2)
        if not source.is_file() or match.group(3) != _block_text(source):
            stale.append(match.group(2))
    return stale


def _block_text(source: pathlib.Path) -> str:
    """What a block of `source` holds: its text, ending in a newline."""
    text = source.read_text()
    return text if text.endswith("\n") else text + "\n"
