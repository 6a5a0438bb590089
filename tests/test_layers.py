"""pi_jax's folders are its layers, and imports only run down them: a model never imports a
learner, a learner never imports the run that drives it, and nothing imports a command."""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "pi_jax"

LAYERS = (
    ("errors", "native"),  # the shared modules: the one-line error every command ends with, C++ builds,
    ("config", "console"),  # the one config type, and what a run shows in the terminal
    ("process",),  # the process as the commands set it up (XLA's flags, the usable cores)
    ("tasks", "models"),  # side by side: neither imports the other
    ("learners",),
    ("run",),
    ("evaluation",),
    ("analysis", "jobs"),  # side by side
)
"""From the bottom up. A module of a layer may import the layers below it and its own folder;
the commands (the modules at the package's top other than config, errors, native and process) may
import any layer, and no layer imports them, nor the package's root (`import pi_jax`), which
re-exports from above every layer."""

RANK = {part: rank for rank, parts in enumerate(LAYERS) for part in parts}
COMMANDS_RANK = len(LAYERS)


def part_of(module: str) -> str:
    """'pi_jax.models.lstm' -> 'models'; 'pi_jax.report' -> 'report'; 'pi_jax' -> ''."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def rank_of(part: str) -> int:
    return RANK.get(part, COMMANDS_RANK)


def module_name(path: pathlib.Path, package: pathlib.Path) -> str:
    relative = path.relative_to(package.parent).with_suffix("")
    parts = relative.parts[:-1] if relative.name == "__init__" else relative.parts
    return ".".join(parts)


def pi_jax_imports(path: pathlib.Path) -> list[tuple[int, str]]:
    """(line, module) of every pi_jax module that `path` imports, at the top or inside a function."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names if alias.name.startswith("pi_jax")]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("pi_jax"):
            if node.module == "pi_jax":  # `from pi_jax import config`: each name is a module
                found += [(node.lineno, f"pi_jax.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, node.module))
    return found


def violations(path: pathlib.Path, package: pathlib.Path = PACKAGE) -> list[str]:
    """Every import of `path` (a file of `package`) that runs up the layers or across to a sibling."""
    own = part_of(module_name(path, package))
    wrong = []
    for line, imported in pi_jax_imports(path):
        target = part_of(imported)
        if own == "" or target == own:  # pi_jax/__init__.py; the own folder
            continue
        if target == "":  # `import pi_jax`: the root sits above every layer, beside the commands
            if rank_of(own) < COMMANDS_RANK:
                wrong.append(f"{path.relative_to(package.parent)}:{line} imports pi_jax, the package's root")
            continue
        up = rank_of(target) > rank_of(own)
        across = rank_of(target) == rank_of(own) < COMMANDS_RANK
        if up or (across and target != own):
            wrong.append(f"{path.relative_to(package.parent)}:{line} imports {imported}")
    return wrong


def test_every_folder_of_the_package_is_a_layer():
    folders = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert folders == set(RANK) - {"config", "errors", "native", "process"}
    for folder in folders:  # each says what it holds and what it may import
        docstring = ast.get_docstring(ast.parse((PACKAGE / folder / "__init__.py").read_text()))
        assert "May import:" in " ".join(docstring.split()), folder


def test_imports_only_run_down_the_layers():
    wrong = [v for path in sorted(PACKAGE.rglob("*.py")) for v in violations(path)]
    assert not wrong, "imports against the layers (tests/test_layers.py LAYERS):\n" + "\n".join(wrong)


@pytest.mark.parametrize(
    ("module", "source", "wrong"),
    [
        ("models/networks.py", "from pi_jax.learners.acktr import kfac\n", True),  # a model imports a learner
        ("models/networks.py", "def f():\n    from pi_jax.tasks.envs import Env\n", True),  # across, lazily
        ("tasks/envs.py", "from pi_jax import train\n", True),  # a layer imports a command
        ("tasks/c_physics.py", "import pi_jax\n", True),  # a layer imports the package's root
        ("tasks/c_physics.py", "from pi_jax.process import usable_cores\n", False),
        ("run/experiment.py", "from pi_jax.learners.ppo.trainer import PPOTrainer\n", False),
        ("report.py", "from pi_jax.jobs.grid import load_sweep\n", False),  # a command imports any layer
        ("learners/ppo/trainer.py", "from pi_jax.learners.onpolicy import gae\n", False),  # its own folder
    ],
)
def test_the_rule_tells_an_import_up_from_one_down(module, source, wrong, tmp_path):
    path = PACKAGE / module
    copy = tmp_path / "pi_jax" / module
    copy.parent.mkdir(parents=True)
    copy.write_text(source)
    found = violations(copy, tmp_path / "pi_jax")
    assert bool(found) == wrong, found
    assert path.is_file()  # the module the case stands for exists
