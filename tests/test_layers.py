"""The import order of the package (``ARCHITECTURE.md``): a module imports only from lower ranks or its own folder,
and siblings of one rank do not import each other. The same inside ``harvest/``, whose subpackages are ranked in
the order its data flows. Every import counts, also those inside functions. The map's rank tables are the ones
enforced here, and name every top-level module and package."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "piezonav"
ARCHITECTURE = Path(__file__).resolve().parents[1] / "ARCHITECTURE.md"
#: Top-level ranks: single-job foundations and data 0, the report mechanism and the user cache 1, the harvest model 2,
#: the env and the agents 3 (siblings), experiments and the flight link 4, the command line 5; ``python -m piezonav``
#: and the package root above.
RANKS = {"files": 0, "validation": 0, "pytrees": 0, "data": 0, "xla": 0, "episodes": 0, "reporting": 1, "user_cache": 1,
         "harvest": 2, "nav": 3, "agents": 3, "experiments": 4, "deploy": 4, "cli": 5, "__main__": 6, "__init__": 6}
#: Lower layers a layer still may not import: the env receives harvest numbers (package data), never the model;
#: the agents know only the env protocol.
FORBIDDEN = {("nav", "harvest"), ("agents", "harvest")}
#: Inside harvest/: inputs → structure → coupled → circuits → studies → report (the package's ``__init__``
#: is its facade and may import any of them; nothing inside imports the facade).
HARVEST_RANKS = {"inputs": 0, "structure": 1, "coupled": 2, "circuits": 3, "studies": 4, "report": 5}


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out += [(node.lineno, node.module)] + [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return [(line, name) for line, name in out if name == "piezonav" or name.startswith("piezonav.")]


def _part(name: str, depth: int) -> str | None:
    parts = name.split(".")
    return parts[depth] if len(parts) > depth else None


def violation(importer: str, imported: str) -> str | None:
    """Why ``importer`` may not import ``imported`` (dotted names), or None."""
    a, b = _part(importer, 1) or "__init__", _part(imported, 1)
    if b is None or a == b and a != "harvest":
        return None
    if b not in RANKS:              # a name imported from the package root: not a layer
        return None
    if (a, b) in FORBIDDEN:
        return f"{a} may not import {b} at all"
    if a != b:
        if RANKS[b] > RANKS[a]:
            return f"rank {RANKS[a]} ({a}) imports rank {RANKS[b]} ({b})"
        if RANKS[b] == RANKS[a]:
            return f"siblings {a} and {b} (rank {RANKS[a]}) import each other"
        return None
    sa, sb = _part(importer, 2), _part(imported, 2)      # both in harvest
    if sa is None:                  # the facade
        return None
    if sb is None:
        return f"harvest.{sa} imports the harvest facade (import from the subpackage)"
    if sb not in HARVEST_RANKS:     # a name re-exported by the facade
        return None
    if sa in HARVEST_RANKS and HARVEST_RANKS[sb] > HARVEST_RANKS[sa]:
        return f"harvest.{sa} (rank {HARVEST_RANKS[sa]}) imports harvest.{sb} (rank {HARVEST_RANKS[sb]})"
    return None


def test_every_module_imports_along_the_layers():
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        importer = _module_name(path)
        for line, imported in _imports(path):
            why = violation(importer, imported)
            if why:
                bad.append(f"{path.relative_to(SRC.parent)}:{line} imports {imported}: {why}")
    assert not bad, "\n".join(bad)


def test_harvest_is_in_subpackages_of_known_rank():
    folders = {p.name for p in (SRC / "harvest").iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders == set(HARVEST_RANKS)
    assert {p.stem for p in (SRC / "harvest").glob("*.py")} == {"__init__"}
    assert {p.stem for p in SRC.glob("*.py")} | {p.name for p in SRC.iterdir() if (p / "__init__.py").exists()} <= set(RANKS)


@pytest.mark.parametrize(("importer", "imported", "bad"), [
    ("piezonav.nav.env", "piezonav.harvest.coupled.arm_table", True),          # nav receives numbers, never the model
    ("piezonav.nav.env", "piezonav.agents.runner", True),                    # siblings
    ("piezonav.agents.runner", "piezonav.nav.env", True),
    ("piezonav.files", "piezonav.harvest", True),
    ("piezonav.files", "piezonav.validation", True),                     # siblings of rank 0
    ("piezonav.reporting", "piezonav.files", False),
    ("piezonav.cli.harvest", "piezonav.harvest.report.document", False),
    ("piezonav.experiments.reproduction_report", "piezonav.agents.plots", False),
    ("piezonav.harvest.inputs.presets", "piezonav.harvest.circuits.optima", True),   # an input reaching down
    ("piezonav.harvest.coupled.frame_coupled", "piezonav.harvest.studies.mission", True),
    ("piezonav.harvest.studies.mission", "piezonav.harvest.coupled.arm_table", False),
    ("piezonav.harvest.studies.section2_audit", "piezonav.harvest", True),           # the facade, from inside
    ("piezonav.harvest", "piezonav.harvest.report.document", False),       # the facade itself
    ("piezonav.nav.params", "piezonav.data", False),
    ("piezonav.agents.common", "piezonav.episodes", False),
    ("piezonav.agents.runner", "piezonav.harvest.coupled.arm_table", True),
])
def test_the_rule_itself(importer, imported, bad):
    assert (violation(importer, imported) is not None) == bad


def _map_ranks(heading_column: str) -> dict[str, int]:
    """The rank table of ``ARCHITECTURE.md`` whose second column is headed ``heading_column``."""
    text = ARCHITECTURE.read_text()
    table = text[text.index(f"| rank | {heading_column} |"):].split("\n\n", 1)[0]
    return {m.group(2): int(m.group(1)) for m in re.finditer(r"^\| (\d+) \| `([\w]+)` \|", table, re.M)}


def test_the_architecture_map_states_the_ranks_enforced_here():
    assert _map_ranks("top level") == RANKS
    assert _map_ranks("harvest/") == HARVEST_RANKS


def test_the_architecture_map_names_every_top_level_module_and_package():
    top = {p.stem for p in SRC.glob("*.py")} | {p.name for p in SRC.iterdir() if (p / "__init__.py").exists()}
    top |= {p.name for p in SRC.iterdir() if p.is_dir() and any(p.glob("*.py"))}
    assert top == set(RANKS), sorted(top ^ set(RANKS))
    subpackages = {p.name for p in (SRC / "harvest").iterdir() if p.is_dir() and any(p.glob("*.py"))}
    assert subpackages == set(HARVEST_RANKS), sorted(subpackages ^ set(HARVEST_RANKS))


def test_no_two_modules_share_a_name():
    """A name says what a module is, once: no two files of the package share one (``runner.py`` twice, or
    ``audit.py`` in two layers, was a maintainer's trap), and no module is named like a folder of the package.
    The command line's modules are the exception by design: ``cli/harvest.py`` is the ``harvest`` layer's
    ``piezonav harvest`` command."""
    stems = [p.stem for p in SRC.rglob("*.py") if p.stem != "__init__" and p.parent.name != "cli"]
    folders = [p.name for p in SRC.rglob("*") if p.is_dir() and (p / "__init__.py").exists()]
    repeated = sorted({s for s in stems + folders if (stems + folders).count(s) > 1})
    assert not repeated, repeated
