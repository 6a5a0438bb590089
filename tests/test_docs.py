"""The docs name what exists: every module in docs/layout.md's map, every preset and sweep file in
docs/usage.md, and every path and test file that the README, docs/ and pyproject.toml name."""

import glob
import pathlib
import re
import tomllib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "pi_jax"
NAME_COLUMN = 32
"""In layout.md's map, a line indented this far continues the description above it."""
FILE_NAME = re.compile(r"[\w.]+(\.py|/),?")
PATH = re.compile(r"(?<![\w/.-])((?:tests|pi_jax|configs|docs|results|notebooks|\.ci)/[\w.*/{},\[\]-]*[\w*/}])")
TEST_FILE = re.compile(r"(?<![\w/.-])(test_\w+\.py)\b")


def mapped_modules(layout: str) -> set[str]:
    """'folder/file.py' paths (relative to pi_jax/) that layout.md's map of pi_jax/ lists.

    A name is at its folder's indent plus two; a name ending in '/' opens a folder, and the
    modules a folder's description names (`onpolicy/  rollout.py (...), gae.py`) are in it.
    """
    block = re.split(r"^pi_jax/\n", layout, maxsplit=1, flags=re.M)[1].split("```", 1)[0]
    found, folders, described = set(), [], None
    for line in block.splitlines():
        indent = len(line) - len(line.lstrip())
        words = line.split()
        if words and indent < NAME_COLUMN:  # an entry: its names, then its description
            depth = indent // 2 - 1
            folders, described = folders[:depth], None
            while words and FILE_NAME.fullmatch(words[0]):
                name = words.pop(0).rstrip(",")
                if name.endswith("/"):  # a folder ends the names: the rest describes it
                    folders = [*folders, name.rstrip("/")]
                    described = "/".join(folders)
                    break
                if name.endswith(".py"):
                    found.add(f"{'/'.join(folders[:depth])}/{name}".lstrip("/"))
        if described is not None:  # a folder's description (and its continued lines) names its modules
            found |= {f"{described}/{name}" for name in re.findall(r"\b(\w+\.py)\b", " ".join(words))}
    return found


def package_modules() -> set[str]:
    """Every module file of pi_jax/ relative to it; a folder's __init__.py is its folder's line."""
    return {
        str(path.relative_to(PACKAGE))
        for path in PACKAGE.rglob("*.py")
        if path.name != "__init__.py" or path.parent == PACKAGE
    }


def test_the_layout_map_reads_names_descriptions_and_folders():
    layout = (
        "pi_jax/\n"
        "  __init__.py                   the package\n"
        "  run/\n"
        "    a.py, b.py                  two modules\n"
        "                                and a continued line naming nothing\n"
        "  learners/\n"
        "    onpolicy/                   what PPO and ACKTR share: c.py (a class), d.py\n"
        "    ppo/                        e.py\n"
        "  f.py  g.py\n"
        "```\n"
    )
    assert mapped_modules(layout) == {
        "__init__.py", "run/a.py", "run/b.py", "learners/onpolicy/c.py", "learners/onpolicy/d.py",
        "learners/ppo/e.py", "f.py", "g.py",
    }  # fmt: skip


def test_every_module_of_the_package_is_in_the_layout_map():
    mapped = mapped_modules((ROOT / "docs" / "layout.md").read_text())
    assert sorted(package_modules() - mapped) == []
    assert sorted(mapped - package_modules()) == []  # and nothing the package no longer has


@pytest.mark.parametrize("folder", ["configs", "configs/sweeps"])
def test_every_preset_and_sweep_file_is_in_the_usage_guide(folder):
    usage = (ROOT / "docs" / "usage.md").read_text()
    missing = [path.stem for path in sorted((ROOT / folder).glob("*.yaml")) if f"`{path.stem}`" not in usage]
    assert missing == [], f"{folder}/: not in docs/usage.md as `name`"


def wheel_paths() -> set[str]:
    """The paths the wheel maps files to (pyproject.toml's force-include), where the sources exist."""
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    mapped = pyproject["tool"]["hatch"]["build"]["targets"]["wheel"]["force-include"]
    return {target for source, target in mapped.items() if (ROOT / source).exists()}


def expanded(path: str) -> list[str]:
    """'a/{b,c}-d' -> ['a/b-d', 'a/c-d'] (shell braces, which the docs use for siblings)."""
    match = re.search(r"\{([^{}]*)\}", path)
    if not match:
        return [path]
    head, tail = path[: match.start()], path[match.end() :]
    return [p for part in match.group(1).split(",") for p in expanded(head + part + tail)]


def missing_paths(document: pathlib.Path) -> list[str]:
    """The paths and test files `document` names that exist neither from the root nor beside it."""
    text, missing = document.read_text(), []
    for match in PATH.finditer(text):
        for path in expanded(match.group(1).split("#")[0].rstrip("/.,")):
            if not (glob.glob(str(ROOT / path)) or glob.glob(str(document.parent / path)) or path in wheel_paths()):
                missing.append(path)
    missing += [name for name in TEST_FILE.findall(text) if not (ROOT / "tests" / name).exists()]
    return missing


def documents() -> list[pathlib.Path]:
    """The README, pyproject.toml and docs/ (the generated reports too), less docs/results/: the
    files behind past measurements, which keep the paths of their day."""
    docs = sorted(p for p in (ROOT / "docs").rglob("*.md") if "results" not in p.relative_to(ROOT / "docs").parts)
    return [ROOT / "README.md", ROOT / "pyproject.toml", *docs]


def test_the_path_check_can_fail(tmp_path):
    document = tmp_path / "doc.md"
    document.write_text("see `tests/test_docs.py`, tests/test_nothing_here.py, test_layers.py, test_gone.py, "
                        "results/gym/Hopper-v5-{pi,mlp,xyz} and docs/usage.md#sweeps.")  # fmt: skip
    assert missing_paths(document) == ["tests/test_nothing_here.py", "results/gym/Hopper-v5-xyz", "test_gone.py"]


@pytest.mark.parametrize("document", documents(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_path_a_document_names_exists(document):
    assert missing_paths(document) == []


def anchor(heading: str) -> str:
    """GitHub's anchor of a markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def broken_links(document: pathlib.Path) -> list[str]:
    """The `[text](file.md#anchor)` links of `document` whose file or heading does not exist."""
    broken = []
    for target, fragment in re.findall(r"\]\(([^)#\s]*\.md|)#([^)\s]+)\)", document.read_text()):
        linked = document.parent / target if target else document
        headings = re.findall(r"^#+ (.+)$", linked.read_text(), re.M) if linked.is_file() else []
        if fragment not in {anchor(h) for h in headings}:
            broken.append(f"{target}#{fragment}")
    return broken


def test_the_link_check_can_fail(tmp_path):
    (tmp_path / "other.md").write_text("# Other\n\n## Table 1, on Gymnasium's tasks\n")
    document = tmp_path / "doc.md"
    document.write_text("# Top\n[a](other.md#table-1-on-gymnasiums-tasks) [b](other.md#gone) [c](#top) [d](#nowhere)")
    assert broken_links(document) == ["other.md#gone", "#nowhere"]


@pytest.mark.parametrize("document", documents()[:1] + documents()[2:], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_link_to_a_heading_finds_it(document):
    assert broken_links(document) == []
