"""The package's structure: no import cycle, deferred imports named, references that resolve.

Import graph (``docs/architecture.md``, "Rules the tests keep"): every ``import`` and
``from ... import`` statement of every module of ``granular_dating`` is an edge - at module
level, inside ``if TYPE_CHECKING:`` and inside functions alike, relative imports resolved to
absolute module names - because a deferred import still is a dependency, and a cycle through
one only waits for the first call to break.  An import inside a function is allowed only with
a comment on its line that names the cost it defers (``# deferred: matplotlib, 0.4 s``);
modules that still have unexplained ones are listed in :data:`PENDING_DEFERRED` with their
count, which may only go down.

References: code, docs and scripts cite the project's own files (``docs/theory.md``,
``docs/formats.md``, tests) and the paper's printed equation numbers.  Guarded by kind, not by
name: a path or document name that is neither in the tree nor a file the code writes, a path
that leaves the repository (``../``), an issue or ticket number, a LaTeX label, a dotted name
``granular_dating.x.y`` that does not resolve to where it is defined.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "granular_dating"

#: Modules (path relative to the repository) that still import inside functions without a
#: comment naming the deferred cost, with the number of such imports: the counts may only go
#: down (hoist the import to the top of the module, or name its cost on its line).
PENDING_DEFERRED: dict[str, int] = {}

#: A comment naming the cost of a deferred import, on the import's own line.
DEFERRED_COMMENT = re.compile(r"#\s*deferred:\s*\S")


def module_name(path: Path) -> str:
    """Dotted module name of a file of the package (``__init__.py`` names its package)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    """Every module of the package by dotted name."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(node: ast.ImportFrom, current: str, is_package: bool) -> str:
    """Absolute module of a ``from X import ...`` statement."""
    if node.level == 0:
        return node.module or ""
    base = current.split(".") if is_package else current.split(".")[:-1]
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def imports(path: Path, known: dict[str, Path]) -> list[tuple[str, int, bool]]:
    """``(imported package module, line, inside a function)`` of every import statement."""
    current = module_name(path)
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(), filename=str(path))
    in_function: set[int] = set()
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            in_function.update(id(n) for n in ast.walk(fn) if n is not fn)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, current, is_package)
            # ``from pkg import sub`` imports the submodule; ``from mod import name`` the module
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                       for a in node.names]
        else:
            continue
        for target in targets:
            found.append((target, node.lineno, id(node) in in_function))
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> package modules it imports (every statement, wherever it is)."""
    known = package_modules()
    graph: dict[str, set[str]] = {name: set() for name in known}
    for name, path in known.items():
        for target, _, _ in imports(path, known):
            # ``import granular_dating.a.b`` also names the module ``a.b``; keep the longest
            # known prefix, the module that is actually loaded
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                graph[name].add(target)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


# --------------------------------------------------------------------------------------
# Import graph
# --------------------------------------------------------------------------------------

def test_the_cycle_finder_finds_a_cycle():
    """The check can fail: a three-module ring and a self-contained pair are found."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": set(), "f": {"g"}, "g": {"f"}}
    assert find_cycles(graph) == [["a", "b", "c"], ["f", "g"]]
    assert find_cycles({"a": {"b"}, "b": set()}) == []


def test_relative_imports_resolve_to_modules():
    """``from . import x``, ``from ..y import z`` and ``import a.b`` become module names."""
    known = package_modules()
    assert "granular_dating" in known and len(known) > 20
    graph = import_graph()
    assert graph and all(t in known for targets in graph.values() for t in targets)
    tree = ast.parse("from . import a\nfrom ..b import c\nfrom .d import e\n")
    nodes = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert [_resolve(n, "p.q.m", False) for n in nodes] == ["p.q", "p.b", "p.q.d"]
    assert [_resolve(n, "p.q", True) for n in nodes] == ["p.q", "p.b", "p.q.d"]


def test_no_import_cycle():
    """No cycle among the package's modules, counting deferred and TYPE_CHECKING imports."""
    cycles = find_cycles(import_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The module graph seen from the top: each subpackage of ``granular_dating`` (``physics``,
    ``inference``, ...) is one node, each module directly in it one node of its own."""

    def top(module: str) -> str:
        parts = module.split(".")
        return ".".join(parts[:2])

    out: dict[str, set[str]] = {}
    for module, targets in graph.items():
        node = top(module)
        out.setdefault(node, set()).update(top(t) for t in targets if top(t) != node)
    for targets in list(out.values()):
        for t in targets:
            out.setdefault(t, set())
    return out


def test_subpackages_do_not_depend_on_each_other_both_ways():
    """No two subpackages (or top-level modules) import each other, even through others:
    the packages follow the layers as the modules do."""
    assert find_cycles(package_graph({"g.a.x": {"g.b.y"}, "g.b.y": {"g.b.z"},
                                      "g.b.z": {"g.a.w"}, "g.a.w": set()})) == [["g.a", "g.b"]]
    cycles = find_cycles(package_graph(import_graph()))
    assert not cycles, "packages that depend on each other: " + "; ".join(
        " <-> ".join(c) for c in cycles)


def test_imports_inside_functions_name_their_cost():
    """An import inside a function carries ``# deferred: <cost>`` on its line."""
    known = package_modules()
    counts: dict[str, int] = {}
    for path in known.values():
        lines = path.read_text().splitlines()
        rel = str(path.relative_to(ROOT))
        for _, lineno, deferred in imports(path, known):
            # the comment may sit on any line of a wrapped statement
            statement = "\n".join(lines[lineno - 1:lineno + 20])
            statement = statement.split(")", 1)[0] if "(" in lines[lineno - 1] else lines[
                lineno - 1]
            if deferred and not DEFERRED_COMMENT.search(statement):
                counts[rel] = counts.get(rel, 0) + 1
    current = "".join(f'    "{f}": {n},\n' for f, n in sorted(counts.items()))
    grown = {f: n for f, n in counts.items() if n > PENDING_DEFERRED.get(f, 0)}
    assert not grown, (f"imports inside functions without '# deferred: <cost>': {grown}; "
                       "hoist them or name the cost on the line")
    stale = {f: (n, counts.get(f, 0)) for f, n in PENDING_DEFERRED.items()
             if counts.get(f, 0) < n}
    assert not stale, f"PENDING_DEFERRED can go down (listed, found): {stale}; now:\n{current}"


#: Layer of every module (``docs/architecture.md``, "Layers"), by its last name so that the
#: flat and the subpackage layouts read the same; ``kinetics.*`` and ``commands.*`` by
#: package.  A module imports only from its own layer or the ones below.
LAYERS: dict[str, int] = {
    # 0 foundation (and the package's lazy facade, which imports nothing at module level)
    "granular_dating": 0, "base": 0, "validation": 0, "textfile": 0, "diskio": 0, "cache": 0,
    "progress": 0,
    # 1 physics
    "constants": 1, "timescales": 1, "restitution": 1, "moments": 1, "laws": 1,
    "mixture_moments": 1,
    # 2 forward models
    "kinetics": 2, "simulation": 2,
    # 3 the cloud and the observations
    "materials": 3, "scene": 3, "observations": 3, "freezeout": 3,
    "sizes": 3,
    # 4 inference
    "parameters": 4, "priors": 4, "likelihood": 4, "fastlike": 4, "settings": 4, "modes": 4,
    "convergence": 4, "moves": 4, "ensemble": 4, "checkpoint": 4, "fitrun": 4, "derived": 4,
    "fitcheck": 4, "sampling": 4, "batch": 4, "lawfit": 4, "ridge": 4, "dating": 4,
    "modelerror": 4, "known": 4, "expansionfit": 4, "mixturefit": 4,
    # 5 scene files (observations, priors and sampler settings from one TOML file)
    "scenefile": 5,
    # 6 outputs
    "results": 6, "plots": 6, "options": 6,
    # 7 the fit (a scene or observations in, a Result out; many fits)
    "fitting": 7,
    # 8 applications
    "demo": 8, "bench": 8,
    # 9 command line
    "cli": 9, "commands": 9,
}
#: Names that may appear in a module path but are not a module's role (subpackages).
_SUBPACKAGES = ("physics", "cloud", "inference", "outputs", "apps")


def layer_of(module: str) -> int | None:
    parts = [p for p in module.split(".") if p not in _SUBPACKAGES]
    for pkg in ("kinetics", "commands", "simulation", "base", "observations"):
        if pkg in parts:
            return LAYERS[pkg]
    return LAYERS.get(parts[-1]) if module != "granular_dating" else 0


def test_every_module_has_a_layer():
    """A new module is placed in a layer (``LAYERS``) before it can be checked."""
    missing = [m for m in package_modules() if layer_of(m) is None]
    assert not missing, f"add to LAYERS (docs/architecture.md, Layers): {missing}"


def upward_edges(graph: dict[str, set[str]]) -> list[str]:
    """Edges from a module to a module of a higher layer."""
    up = []
    for module, targets in graph.items():
        for target in targets:
            lm, lt = layer_of(module), layer_of(target)
            if lm is not None and lt is not None and lt > lm:
                up.append(f"{module} (layer {lm}) -> {target} (layer {lt})")
    return sorted(up)


def test_imports_go_down_the_layers():
    """No module imports from a layer above its own (deferred imports included)."""
    up = upward_edges(import_graph())
    assert not up, "imports up the layers:\n" + "\n".join(up)
    # the check can fail: the foundation reaching up to the cloud is caught
    assert upward_edges({"granular_dating.base.validation": {"granular_dating.cloud.scene"},
                         "granular_dating.cloud.scene": {"granular_dating.base.validation"}}) == [
        "granular_dating.base.validation (layer 0) -> granular_dating.cloud.scene (layer 3)"]
    assert layer_of("granular_dating.inference.sampling") == 4
    assert layer_of("granular_dating.fitting") == 7
    assert layer_of("granular_dating.kinetics.table") == 2
    assert layer_of("granular_dating.commands.demo") == 9


def test_import_granular_dating_imports_no_module_of_it():
    """The facade is lazy: ``granular_dating/__init__.py`` imports none of its modules."""
    init = PACKAGE / "__init__.py"
    inside = [t for t, _, _ in imports(init, package_modules()) if t.startswith("granular_dating")]
    assert inside == []


# --------------------------------------------------------------------------------------
# References
# --------------------------------------------------------------------------------------

#: Equation labels of the LaTeX source of [BP01]; the printed paper shows numbers only.
BP01_LABELS = ("restdef", "epsC1C2", "collint", "veldis", "deftemp1", "Soninexp",
               "Soninfewfirst", "a2Noije", "genscal", "geneqveldis", "dimlcolint", "chiscal",
               "deltaprime", "dTdt", "momeq", "nukp", "eqa2", "mupa2", "mu2A", "mu4A",
               "genseteq1", "genseteq2", "expudel", "a21gensolLi", "a21tsmallsol",
               "a21tlargesol", "T(t)del1")

#: (what, pattern) of references a reader of the repository cannot follow.
FORBIDDEN: tuple[tuple[str, re.Pattern[str]], ...] = (
    # the word for a ticket followed by its number, a hash and a number, or the abbreviation
    # of a pull request with a number: a tracker the repository does not hold (an upstream
    # project's thread is cited with its name, ``dfm/emcee pull request 531``)
    ("an issue or ticket number", re.compile(r"\b(?i:issues?) #?\d|(?<![\w&/])#\d+\b|\bPR ?#?\d")),
    # ``eq. (mu2A)``, ``eqs. (24), (mu4A)``: a parenthesised equation reference that is not a
    # number (``(24)``, ``(24a)``, ``(C.3)`` are numbers)
    ("a LaTeX label in eq. parentheses",
     re.compile(r"\b[Ee]qs?\.\s*(?:after\s+)?(?:\(\s*[\w.]+\s*\)\s*(?:,|and|–|-|/)\s*)*"
                r"\((?![A-Z]?\.?\d+[a-z]?\))[^)\s]*\)")),
    # ``eq. tau0``, ``eq. ``epsC1C2````: a word after "eq." where a number belongs
    ("a LaTeX label after eq.", re.compile(r"\b[Ee]qs?\.\s*(?:after\s+)?`*(?=[A-Za-z])"
                                           r"(?!after\b)(\w+)")),
    ("a LaTeX label of [BP01]",
     re.compile(r"(?<![\w])(?:" + "|".join(re.escape(x) for x in BP01_LABELS) + r")(?![\w])")),
)

#: Trees whose text is checked.
CHECKED = ("granular_dating", "docs", "scripts")
SUFFIXES = {".py", ".md", ".toml", ".txt", ".rst"}


def _text_files() -> list[Path]:
    out = []
    for top in CHECKED:
        out += [p for p in sorted((ROOT / top).rglob("*"))
                if p.is_file() and p.suffix in SUFFIXES and "_build" not in p.parts]
    return out


def offending_lines(text: str) -> list[tuple[int, str, str]]:
    """``(line, what, match)`` of every forbidden reference in ``text``."""
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        for what, pattern in FORBIDDEN:
            m = pattern.search(line)
            if m:
                out.append((i, what, m.group(0)))
    return out


#: The word for a ticket, kept apart from any number so that this file names no ticket.
_TICKET = "issue"


@pytest.mark.parametrize(("line", "bad"), [
    (f"fixed in {_TICKET} 5", True),
    ("see Issue #5", True),
    ("the walkers of #12", True),
    ("as PR 7 did", True),
    ("the DE move of dfm/emcee pull request 531", False),
    ("the colour #1f77b4", False),
    ("[BP01] eq. (mu2A)", True),
    ("[BP01] eqs. (24), (mu4A)", True),
    ("[BP01] eq. genseteq2", True),
    ("[BP01] after eq. ``epsC1C2``", True),
    ("the genseteq1 form", True),
    ("[BP01] eq. (24)", False),
    ("[BP01] eqs. (24), (25)", False),
    ("[BP01] eqs. (21)–(23)", False),
    ("[BP01] after eq. (28)", False),
    ("docs/theory.md, item 3", False),
    ("tau0 = 5 / (16 q0 delta)", False),
])
def test_reference_patterns(line, bad):
    """The patterns catch each kind of unfollowable reference and pass the right forms."""
    assert bool(offending_lines(line)) == bad


def test_no_reference_outside_the_repository():
    """No issue or ticket numbers and no LaTeX equation labels."""
    found = []
    for path in _text_files():
        if path == Path(__file__).resolve():
            continue
        for line, what, match in offending_lines(path.read_text(errors="replace")):
            found.append(f"{path.relative_to(ROOT)}:{line}: {what}: {match!r}")
    assert not found, "\n".join(found)


#: Anything written like a file: ``docs/theory.md``, ``../x/y.tex``, ``table.py``, ``a.json``.
PATH_LIKE = re.compile(r"(?<![\w/.:@-])((?:\.\.?/)*(?:[\w.-]+/)*[\w-][\w.-]*"
                       r"\.(?:md|rst|tex|bib|pdf|py|toml|json|npz|csv|txt|ipynb|sh))(?![\w/])")

#: A document: a bare name of one of these must be a file of the tree.
DOCUMENT = re.compile(r"^[\w-]+\.(?:md|rst|tex|bib|pdf)$")

#: A file name in a string literal of the code: a file the code writes or reads.
NAME_LITERAL = re.compile(r"[\"']([\w-][\w.-]*\.\w+)[\"']")


@cache
def tree_files() -> tuple[frozenset[str], frozenset[str]]:
    """Paths of the tree (relative to the root, and every tail of one: ``kinetics/table.py``)
    and the file names the code writes or reads."""
    skip = {".git", ".venv", "__pycache__", "_build", ".pytest_cache"}
    files = [p.relative_to(ROOT).parts for p in ROOT.rglob("*")
             if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]
    paths = frozenset("/".join(parts[i:]) for parts in files for i in range(len(parts)))
    written = frozenset(n for parts in files if parts[-1].endswith(".py")
                        for n in NAME_LITERAL.findall(ROOT.joinpath(*parts).read_text(
                            errors="replace")))
    return paths, written


def unfollowable_paths(text: str, here: Path, paths: frozenset[str] = frozenset(),
                       written: frozenset[str] = frozenset()) -> list[str]:
    """Paths in ``text`` (a line of a file in ``here``) that a reader cannot open: ``../``
    out of the repository or to nothing, a path that is not in the tree (from the root, from
    ``here`` or as the tail of a path of the tree) and whose name is no file the code writes,
    a bare document name that is no file of the tree.  Placeholders (``NN_name.py``) and
    globs are not paths."""
    out = []
    for cited in PATH_LIKE.findall(text):
        if PLACEHOLDER.search(cited) or "*" in cited:
            continue
        if cited.startswith("../"):
            target = (here / cited).resolve()
            if not (target.is_relative_to(ROOT) and target.exists()):
                out.append(cited)
            continue
        rel = cited.removeprefix("./")
        if "/" in rel:
            found = rel in paths or (here / rel).exists()
            if not found and rel.rsplit("/", 1)[-1] not in written:
                out.append(cited)
        elif DOCUMENT.match(rel) and rel not in paths and rel not in written:
            out.append(cited)
    return out


@pytest.mark.parametrize(("line", "bad"), [
    ("the derivation of notes/derivation.md, item 3", True),
    ("cite ``../notes/x.tex``", True),
    ("as written in derivation.md", True),
    ("see ../../elsewhere/a.py", True),
    ("docs/theory.md and kinetics/table.py", False),
    ("the tables of data/validity.json", False),
    ("README.md, theory.md", False),
    ("results in out/summary.json", False),
    ("from docutils.parsers.rst import Directive", False),
    ("run examples/NN_name.py", False),
])
def test_path_patterns(line, bad):
    """The path check catches each kind of unfollowable path and passes the tree's files."""
    paths, written = tree_files()
    assert "docs/theory.md" in paths and "summary.json" in written
    assert bool(unfollowable_paths(line, ROOT / "docs", paths, written)) == bad


def test_every_path_can_be_followed():
    """Every path and document name in code, docs and scripts is a file of the tree or one
    the code writes."""
    paths, written = tree_files()
    found = []
    for path in _text_files():
        if path == Path(__file__).resolve():
            continue
        for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            for cited in unfollowable_paths(line, path.parent, paths, written):
                found.append(f"{path.relative_to(ROOT)}:{i}: {cited}")
    assert not found, "\n".join(found)


#: A dotted name of the package: ``granular_dating.inference.modes.Mode``.
DOTTED = re.compile(r"(?<![\w.])granular_dating(?:\.\w+)+")


@cache
def dotted_problem(ref: str) -> str | None:
    """Why ``ref`` does not name what it says (``None`` if it does): the longest importable
    module prefix, then attributes; a class or function named through a module (not a
    package) must be defined in that module."""
    parts = ref.split(".")
    k = len(parts)
    while k > 1:
        try:
            obj = importlib.import_module(".".join(parts[:k]))
            break
        except ImportError:
            k -= 1
    else:
        obj = importlib.import_module(parts[0])
    for i, attr in enumerate(parts[k:]):
        owner = obj
        if not hasattr(owner, attr):
            return f"no {attr!r} in {'.'.join(parts[:k + i])}"
        obj = getattr(owner, attr)
        if (inspect.ismodule(owner) and not hasattr(owner, "__path__")
                and (inspect.isclass(obj) or inspect.isfunction(obj))
                and obj.__module__ != owner.__name__):
            return f"{attr} is defined in {obj.__module__}"
    return None


def test_dotted_name_check_can_fail():
    assert dotted_problem("granular_dating.inference.modes.Mode") is None
    assert dotted_problem("granular_dating.inference.sampling.Mode") == (
        "Mode is defined in granular_dating.inference.modes")
    assert dotted_problem("granular_dating.inference.nothing.x") == (
        "no 'nothing' in granular_dating.inference")


def test_dotted_names_resolve_where_they_are_defined():
    """``granular_dating.x.y.Z`` in code, docs, scripts and tests names a module, or an
    attribute where it is defined (a re-export is marked ``re-exported`` on its line)."""
    found = []
    for path in sorted(set(_text_files() + sorted((ROOT / "tests").glob("*.py")))):
        if path == Path(__file__).resolve():
            continue
        for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if "re-exported" in line:
                continue
            for ref in DOTTED.findall(line):
                why = dotted_problem(ref)
                if why:
                    found.append(f"{path.relative_to(ROOT)}:{i}: {ref}: {why}")
    assert not found, "\n".join(found)


#: A repository file named in a docstring or comment: ``docs/x.md``, ``tests/test_x.py`` ...
CITED_FILE = re.compile(r"(?<![\w/.-])((?:docs|tests|scripts|examples|benchmarks|granular_dating)"
                        r"/[\w./-]*\w\.(?:md|py|toml|json|npz|csv|ipynb|sh))")


#: A placeholder in a cited path (``examples/NN_name.py``, ``out/NAME/``): not a file.
PLACEHOLDER = re.compile(r"(?<![A-Za-z])[A-Z]{2,}(?![a-z])")


def cited_files(text: str) -> list[str]:
    """Repository paths cited in ``text`` (placeholders left out)."""
    return [c for c in CITED_FILE.findall(text) if not PLACEHOLDER.search(c)]


def test_cited_file_pattern():
    """Paths are found with their directory; placeholders and URLs' tails are not paths."""
    assert cited_files("see docs/theory.md, tests/test_x.py.") == [
        "docs/theory.md", "tests/test_x.py"]
    assert cited_files("run examples/NN_name.py; https://x.org/docs/a.md") == []


def test_every_cited_file_exists():
    """Every repository file that code, docs, scripts or tests cite exists."""
    missing = []
    files = _text_files() + sorted((ROOT / "tests").glob("*.py"))
    for path in sorted(set(files)):
        if path == Path(__file__).resolve():
            continue
        for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            for cited in cited_files(line):
                if not (ROOT / cited).exists():
                    missing.append(f"{path.relative_to(ROOT)}:{i}: {cited}")
    assert not missing, "\n".join(missing)


# --------------------------------------------------------------------------------------
# One fact in one place
# --------------------------------------------------------------------------------------

#: fact -> (how it is recognised in code, the one module that writes it): a string literal
#: equal to it, or an expression whose source matches the pattern.
FACTS: dict[str, tuple[str | re.Pattern[str], str]] = {
    "the unit of A alpha^(2/5)": ("s(1/5) / m(1/5)", "physics/constants.py"),
    "the name of the summary file": ("summary.json", "base/diskio.py"),
    "the name of the posterior file": ("posterior.nc", "base/diskio.py"),
    "the collision factor b0 = (3/4) r0 = sqrt(2) / (4 sqrt(pi))":
        (re.compile(r"^0\.75 \* r0$|sqrt\(2\) / \(4 \*"), "physics/constants.py"),
    "the moment polynomial mu_p(a2, a3)": (re.compile(r"a3 \* \(c\[(?:\.\.\., |:, )?0, 1\]"),
                                           "physics/moments.py"),
}


def fact_sites(sources: dict[str, str]) -> dict[str, set[str]]:
    """The files (keys of ``sources``) whose code writes each fact of :data:`FACTS`."""
    sites: dict[str, set[str]] = {fact: set() for fact in FACTS}
    for name, source in sources.items():
        for node in ast.walk(ast.parse(source)):
            for fact, (sign, _) in FACTS.items():
                if isinstance(sign, str):
                    hit = isinstance(node, ast.Constant) and node.value == sign
                else:
                    hit = isinstance(node, ast.BinOp) and bool(sign.search(ast.unparse(node)))
                if hit:
                    sites[fact].add(name)
    return sites


def test_the_fact_finder_finds_a_copy():
    """The check can fail: a second unit string, file name, constant or polynomial is found."""
    copy = ('U = "s(1/5) / m(1/5)"\nF = out / "summary.json"\nb = 0.75 * r0\n'
            'B = float(np.sqrt(2) / (4 * np.sqrt(np.pi)))\n'
            'm = c[0, 0] + a2 * c[1, 0] + a3 * (c[0, 1] + a3 * c[0, 2])\n')
    found = fact_sites({"copy.py": copy, "clean.py": '"""s(1/5) / m(1/5), summary.json"""'})
    assert {f for f, where in found.items() if where == {"copy.py"}} == set(FACTS) - {
        "the name of the posterior file"}


def test_facts_are_written_once():
    """Each fact of :data:`FACTS` is written in its one module; the others import it."""
    sources = {p.relative_to(PACKAGE).as_posix(): p.read_text()
               for p in sorted(PACKAGE.rglob("*.py"))}
    sites = fact_sites(sources)
    wrong = {fact: sorted(where) for fact, where in sites.items()
             if where != {FACTS[fact][1]}}
    assert not wrong, f"written elsewhere than in its one module: {wrong}"
