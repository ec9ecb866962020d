"""The docs: the README's size and quick start, every relative link, and one topic table.

The topic and service tables of docs/ros-interface.md are checked against
``slip_ros.topics`` (names, types, which topics are latched), and no other page or
docstring may carry a topic table of its own.  No ROS needed.
"""

from __future__ import annotations

import ast
import re
import unicodedata
from pathlib import Path

import pytest

from slip_ros.topics import LATCHED_TOPICS, SERVICES, TOPICS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
INTERFACE = DOCS / "ros-interface.md"
PAGES = [README, *sorted(DOCS.glob("*.md"))]
MAX_README_LINES = 200

_FENCE = re.compile(r"^```.*?^```", re.M | re.S)
_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
_ROW = re.compile(r"^\|(.*)\|\s*$")


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code (no links are read from them)."""
    return _CODE.sub("", _FENCE.sub("", text))


def _slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to '-'."""
    text = _CODE.sub(lambda m: m.group(0)[1:-1], heading.strip()).lower()
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return kept.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = _FENCE.sub("", path.read_text())
    return {_slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*?)\s*#*\s*$", text, re.M)}


def _links(path: Path) -> list[str]:
    return [m.group(1) for m in _LINK.finditer(_prose(path.read_text()))]


def _table(path: Path, name: str) -> list[list[str]]:
    """The rows (cells, stripped) of the table between ``<!-- name: begin`` and
    ``<!-- name: end -->``, header and separator left out."""
    text = path.read_text()
    match = re.search(rf"<!-- {name}: begin[^>]*-->\n(.*?)<!-- {name}: end -->", text, re.S)
    assert match, f"{path.name}: no table between the markers '<!-- {name}: begin' and 'end'"
    rows = []
    for line in match.group(1).splitlines():
        row = _ROW.match(line.strip())
        if row:
            rows.append([c.strip() for c in re.split(r"(?<!\\)\|", row.group(1))])
    return rows[2:]


def _code_cell(cell: str) -> str:
    match = re.fullmatch(r"`([^`]+)`", cell)
    assert match, f"expected one `name` in the cell, got {cell!r}"
    return match.group(1)


def test_readme_is_short():
    lines = README.read_text().count("\n")
    assert lines <= MAX_README_LINES, f"README.md has {lines} lines, at most {MAX_README_LINES}"


def test_readme_quick_start_is_two_commands():
    text = README.read_text()
    section = text.split("## Quick start", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ["./scripts/quickstart.sh", "./scripts/run-tests.sh"]
    assert './scripts/run-tests.sh -m "not ros and not slow"' in text


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page):
    broken = []
    for link in _links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", link):  # http:, https:, mailto:
            continue
        target, _, anchor = link.partition("#")
        path = (page.parent / target).resolve() if target else page
        if not path.exists():
            broken.append(f"{link} (no file {path.relative_to(ROOT)})")
        elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
            broken.append(f"{link} (no heading #{anchor} in {path.name})")
    assert not broken, f"{page.name}: broken links: " + "; ".join(broken)


def test_docs_pages_are_linked_from_the_readme():
    linked = {(README.parent / link.partition("#")[0]).resolve() for link in _links(README)}
    missing = [p.name for p in DOCS.glob("*.md") if p.resolve() not in linked]
    assert not missing, f"docs pages the README does not link to: {missing}"


def test_topic_table_is_topics_py():
    rows = _table(INTERFACE, "topics")
    names = [_code_cell(r[0]) for r in rows]
    assert len(names) == len(set(names)), f"a topic twice in the table: {names}"
    assert set(names) == set(TOPICS), (
        f"missing: {sorted(set(TOPICS) - set(names))}, "
        f"not in topics.py: {sorted(set(names) - set(TOPICS))}"
    )
    for row in rows:
        name, type_, qos = _code_cell(row[0]), _code_cell(row[1]), row[2]
        assert type_ == TOPICS[name], f"{name}: the table says {type_}, topics.py {TOPICS[name]}"
        assert (qos == "latched") == (name in LATCHED_TOPICS), (
            f"{name}: QoS {qos!r}, latched in topics.py: {name in LATCHED_TOPICS}"
        )


def test_service_table_is_topics_py():
    names = [_code_cell(r[0]) for r in _table(INTERFACE, "services")]
    assert sorted(names) == sorted(SERVICES), (
        f"missing: {sorted(set(SERVICES) - set(names))}, "
        f"extra: {sorted(set(names) - set(SERVICES))}"
    )
    # the page states one type for all of them
    assert set(SERVICES.values()) == {"std_srvs/srv/Trigger"}
    assert "All are `std_srvs/srv/Trigger`" in INTERFACE.read_text()


def _topic_rows(text: str) -> list[str]:
    """Markdown table rows whose first cell is a topic of topics.py (or a list of them)."""
    out = []
    for line in text.splitlines():
        row = _ROW.match(line.strip())
        if not row:
            continue
        names = re.fullmatch(r"`([^`]+)`(?:\s*,\s*`([^`]+)`)*", row.group(1).split("|")[0].strip())
        if names and any(n in TOPICS for n in names.groups() if n):
            out.append(line)
    return out


@pytest.mark.parametrize(
    "page", [p for p in PAGES if p != INTERFACE], ids=lambda p: p.relative_to(ROOT).as_posix()
)
def test_no_other_topic_table_in_the_docs(page):
    rows = _topic_rows(page.read_text())
    assert not rows, f"{page.name} has topic table rows (the table is in {INTERFACE.name}): {rows}"


_TYPE = re.compile(r"\b[a-z_]+_msgs/(msg/)?[A-Z]\w*")


def _docstring_tables(path: Path) -> list[str]:
    """Names of the docstrings in ``path`` holding a topic table: three or more lines that
    start with a topic of topics.py and name a message type."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        doc = ast.get_docstring(node, clean=False)
        if not doc:
            continue
        rows = {
            line.split()[0].rstrip(",")
            for line in doc.splitlines()
            if line.split() and line.split()[0].rstrip(",") in TOPICS and _TYPE.search(line)
        }
        if len(rows) >= 3:
            found.append(getattr(node, "name", "module"))
    return found


def test_no_topic_table_in_docstrings():
    sources = [p for d in ("slip_ros", "launch", "bench") for p in (ROOT / d).rglob("*.py")]
    offenders = [f"{p.relative_to(ROOT)}: {name}" for p in sources for name in _docstring_tables(p)]
    assert not offenders, (
        "topic tables in docstrings (the table is docs/ros-interface.md, "
        f"the names slip_ros/topics.py): {offenders}"
    )


PACKAGE = ROOT / "slip_ros"
_SUBPACKAGES = "model|planning|bag|analysis|studies|nodes|cli|topics|resources"
_MODULE_NAME = re.compile(rf"`((?:slip_ros[./])?(?:{_SUBPACKAGES})(?:[./]\w+)*(?:\.py)?/?)`")
_DATA_FILES = (".json", ".csv", ".png", ".md", ".yaml", ".npz", ".mcap", ".xml")


def _defined(path: Path) -> dict[str, ast.AST]:
    """Top-level names of a module (definitions, assignments, imports) -> their node."""
    names = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names[node.name] = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                for name in ast.walk(target):
                    if isinstance(name, ast.Name):
                        names[name.id] = node
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                names[(alias.asname or alias.name).split(".")[0]] = node
    return names


def _resolves(token: str) -> bool:
    """Whether a module path (``planning/table.py``, ``nodes/sim/``) or dotted name
    (``slip_ros.model.batch.stride_batch``, ``model.terrain.BOUNDS``) exists in slip_ros."""
    token = token.removeprefix("slip_ros/").removeprefix("slip_ros.")
    if "/" in token or token.endswith(".py"):
        return (PACKAGE / token).exists()
    here, parts = PACKAGE, token.split(".")
    while parts and ((here / parts[0]).is_dir() or (here / f"{parts[0]}.py").is_file()):
        here = here / parts.pop(0)
    if not parts:
        return True
    module = here / "__init__.py" if here.is_dir() else here.with_suffix(".py")
    names = _defined(module) if module.is_file() else {}
    node = names.get(parts[0])
    if node is None or len(parts) == 1:
        return node is not None
    return (
        isinstance(node, ast.ClassDef)
        and any(
            getattr(item, "name", None) == parts[1]
            or any(
                isinstance(t, ast.Name) and t.id == parts[1] for t in getattr(item, "targets", [])
            )
            for item in node.body
        )
        and len(parts) == 2
    )


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_module_names_exist(page):
    tokens = {m.group(1) for m in _MODULE_NAME.finditer(_FENCE.sub("", page.read_text()))}
    missing = sorted(t for t in tokens if not t.endswith(_DATA_FILES) and not _resolves(t))
    assert not missing, f"{page.name} names modules or attributes slip_ros does not have: {missing}"


def test_test_files_named_in_the_docs_exist():
    text = _FENCE.sub("", (DOCS / "testing.md").read_text())
    names = set(re.findall(r"`(test_[\w*]+\.py)`", text))
    here = {p.name for p in Path(__file__).parent.rglob("test_*.py")}
    missing = sorted(n for n in names if not any(Path(h).match(n) for h in here))
    assert not missing, f"docs/testing.md names test files that do not exist: {missing}"
