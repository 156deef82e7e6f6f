"""The repository explains itself: nothing points outside it, cited equations are explained.

Every equation number the code cites has a heading in docs/theory.md; docs/core_api.md
names only what the code has, and every controller kind; the README stays short enough to
read (at most 150 lines, none over 200 characters) and starts with what a newcomer runs.
ROS-free and fast (the API names of the node modules are checked in a ``ros`` test)
(``git grep`` and regular expressions). The grep tests need a git checkout (CI has one) and
skip only when there is none.
"""

import importlib
import pathlib
import re
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
THEORY = REPO / "docs" / "theory.md"
CORE_API = REPO / "docs" / "core_api.md"
README = REPO / "README.md"
#: Hand-written pages held to the README's line length (results.md and adaptive.md are
#: written by generators, whose table rows are one line each).
SHORT_LINED = ["README.md", "docs/realtime.md", "docs/operations.md", "docs/contributing.md",
               "docs/core_api.md"]
README_MAX_LINES = 150
MAX_LINE = 200
#: This file must spell the forbidden patterns, so every grep leaves it out.
SELF = ":!test/test_docs.py"

# The patterns are assembled from pieces: written out whole they would be hits themselves
# (this file is excluded anyway; the pieces keep copies of it harmless too).
_MD = r"\.md"
#: Names of material that lives outside the repository (matched in any case: the repo's own
#: hardware document is docs/hardware_notes.md, so it never looks like one of them).
OUTSIDE_DOCS = "|".join(
    [name + _MD for name in ("EQUATIONS", "HARD" + "WARE", "ENVIRON" + "MENT")]
    + ["seed" + "-paper", r"\.\./" + "shared"]
)
#: A tracker reference ("iss" "ue" and a number) instead of saying what is meant.
ISSUE_REF = "iss" + "ue[ -]?#?[0-9]"
#: Absolute paths of a particular machine. No file needs one: code that wants a scratch
#: directory asks `tempfile.gettempdir()`, so there is no allow-list.
MACHINE_PATHS = "|".join("/" + d + "/" for d in ("work", "root", "home", "tmp"))


def _git(*args):
    return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True,
                          check=False)  # fmt: skip


def _require_checkout():
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    if _git("rev-parse", "--is-inside-work-tree").stdout.strip() != "true":
        pytest.skip("not a git checkout")


def git_grep(pattern, ignore_case=False):
    """Return the ``path:line:text`` hits of the extended regex ``pattern`` in the repo.

    Tracked files and untracked ones that are not ignored (new files count too), text files
    only, this file excluded.
    """
    args = ["grep", "-n", "-I", "-E", "--untracked"]
    if ignore_case:
        args.append("-i")
    res = _git(*args, "-e", pattern, "--", ".", SELF)
    # git grep: 0 = hits, 1 = none, anything else = the grep itself failed.
    assert res.returncode in (0, 1), res.stderr
    return res.stdout.splitlines()


# --- equation citations ---------------------------------------------------------------------

#: "Eq. 11", "Eqs. 33, 34", "Eqs. 35–43", "Eq. 26/33/34", "Eqs. 40 and 41".
_EQ = re.compile(r"\bEqs?\.\s*(\d+(?:\s*(?:,|/|–|-|and)\s*\d+)*)")
_NUM_OR_RANGE = re.compile(r"(\d+)\s*[–-]\s*(\d+)|(\d+)")


def cited_equations(text):
    """Return the set of equation numbers ``text`` cites, ranges expanded.

    Parameters
    ----------
    text : str

    Returns
    -------
    set of int
    """
    out = set()
    for m in _EQ.finditer(text):
        for a, b, single in _NUM_OR_RANGE.findall(m.group(1)):
            if single:
                out.add(int(single))
            else:
                lo, hi = sorted((int(a), int(b)))
                out.update(range(lo, hi + 1))
    return out


def explained_equations(markdown):
    """Return the equation numbers named in the Markdown headings of ``markdown``."""
    heads = [line for line in markdown.splitlines() if line.lstrip().startswith("#")]
    return cited_equations("\n".join(heads))


def missing_equations(sources, markdown):
    """Return ``{number: [file, ...]}`` for numbers cited in ``sources`` without a heading.

    Parameters
    ----------
    sources : dict of str to str
        File name to file text.
    markdown : str
        The text of the theory page.
    """
    have = explained_equations(markdown)
    missing = {}
    for name, text in sorted(sources.items()):
        for n in sorted(cited_equations(text) - have):
            missing.setdefault(n, []).append(name)
    return missing


def _python_sources():
    skip = {".venv", "build", "install", "log", "__pycache__", ".git"}
    out = {}
    for path in REPO.rglob("*.py"):
        rel = path.relative_to(REPO)
        if skip.intersection(rel.parts) or rel.parts[0].startswith(".venv"):
            continue
        if rel.as_posix() == "test/test_docs.py":  # cites Eq. 999 on purpose
            continue
        out[rel.as_posix()] = path.read_text(encoding="utf-8", errors="replace")
    return out


# --- tests ----------------------------------------------------------------------------------


def test_no_pointer_to_material_outside_the_repo():
    _require_checkout()
    hits = git_grep(OUTSIDE_DOCS, ignore_case=True)
    assert not hits, "cite docs/theory.md or docs/hardware_notes.md instead:\n" + "\n".join(hits)


def test_no_tracker_references():
    _require_checkout()
    hits = git_grep(ISSUE_REF, ignore_case=True)
    assert not hits, "say what the thing is, not its issue number:\n" + "\n".join(hits)


def test_no_absolute_machine_paths():
    _require_checkout()
    hits = git_grep(MACHINE_PATHS)
    assert not hits, "no file may name a path of one machine:\n" + "\n".join(hits)


def test_patterns_catch_what_they_are_for():
    # The grep patterns are plain POSIX extended regexes, so Python's re reads them the same.
    outside, issue, paths = (re.compile(OUTSIDE_DOCS, re.I), re.compile(ISSUE_REF, re.I),
                             re.compile(MACHINE_PATHS))  # fmt: skip
    for text in ("see " + "EQUATIONS" + ".md", "../" + "shared/x", "the " + "seed" + "-paper"):
        assert outside.search(text), text
    assert not outside.search("docs/hardware_notes.md and docs/theory.md")
    for text in ("(iss" + "ue 4)", "Iss" + "ue #3", "iss" + "ue-12"):
        assert issue.search(text), text
    assert not issue.search("no issue here; 4 wheels")
    assert paths.search("log to /" + "tmp/x.log") and not paths.search("/dev/port")


def test_every_cited_equation_has_a_heading_in_theory():
    missing = missing_equations(_python_sources(), THEORY.read_text(encoding="utf-8"))
    assert not missing, (
        "equations cited in code without a heading in docs/theory.md: "
        + "; ".join(f"Eq. {n} ({', '.join(files)})" for n, files in missing.items())
    )


def test_equation_extraction_reads_lists_and_ranges():
    # Each form the code and docs use, with the numbers it must yield written out.
    assert cited_equations("the law (Eq. 14).") == {14}
    assert cited_equations("Eqs. 33, 34 as printed") == {33, 34}
    assert cited_equations("Eq. 26/33/34") == {26, 33, 34}
    assert cited_equations("Eqs. 35–43") == set(range(35, 44))
    assert cited_equations("Eqs. 12-15 and Eq. 2") == {12, 13, 14, 15, 2}
    assert cited_equations("Eqs. 40 and 41") == {40, 41}
    assert cited_equations("no equation; Fig. 9; eq. 3 in lower case is prose") == set()


def test_the_heading_check_can_fail():
    # A citation of an equation theory.md does not explain must be reported, with its file.
    theory = THEORY.read_text(encoding="utf-8")
    assert 999 not in explained_equations(theory)
    missing = missing_equations({"fake.py": "see Eq. 999 and Eq. 11"}, theory)
    assert missing == {999: ["fake.py"]}
    # And a heading is what counts, not a mention in the body text.
    assert missing_equations({"x.py": "Eq. 7"}, "# Title\nEq. 7 in a paragraph\n") == {
        7: ["x.py"]
    }
    assert missing_equations({"x.py": "Eq. 7"}, "### Eqs. 5–8 — a range heading\n") == {}


# --- the README and the hand-written pages ------------------------------------------------


def long_lines(text, limit=MAX_LINE):
    """Return ``[(line number, length), ...]`` of the lines of ``text`` over ``limit``."""
    return [(i, len(line)) for i, line in enumerate(text.splitlines(), 1) if len(line) > limit]


def test_readme_is_at_most_150_lines():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines: move detail into docs/"


def test_no_line_of_the_readme_or_the_hand_written_pages_is_over_200_characters():
    hits = {name: long_lines((REPO / name).read_text(encoding="utf-8")) for name in SHORT_LINED}
    hits = {name: h for name, h in hits.items() if h}
    assert not hits, f"lines over {MAX_LINE} characters (line, length): {hits}"


def test_the_line_checks_can_fail():
    assert long_lines("short\n" + "x" * 201 + "\n" + "y" * 200) == [(2, 201)]


def test_the_readme_first_screen_has_the_two_commands_and_the_robot_pc_path():
    first = "\n".join(README.read_text(encoding="utf-8").splitlines()[:45])
    for text in ("make demo", "make test", "Jazzy", "colcon build", "ros2 run omni_polar"):
        assert text in first, text


def test_the_moved_sections_are_where_the_readme_points():
    readme = README.read_text(encoding="utf-8")
    for page, heading in (("docs/realtime.md", "## Real-time scheduling"),
                          ("docs/operations.md", "## Monitoring from a laptop"),
                          ("docs/operations.md", "## Two robots"),
                          ("docs/operations.md", "## Ground truth with motion capture"),
                          ("docs/contributing.md", "## Where to put a change")):
        assert page in readme, page
        assert heading in (REPO / page).read_text(encoding="utf-8"), (page, heading)


def test_every_test_file_contributing_names_exists():
    text = (REPO / "docs" / "contributing.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`(test_[a-z0-9_]+\.py)`", text))
    assert len(named) > 10
    assert not sorted(n for n in named if not (REPO / "test" / n).exists())


# --- docs/core_api.md against the code ----------------------------------------------------

_API_HEADING = re.compile(r"^### (`[\w.]+`(?:, `[\w.]+`)*)\s*$")


def api_sections(markdown):
    """Return ``[(modules, names), ...]`` of core_api.md's ``### `module``` sections.

    ``modules`` are the heading's module paths (under ``omni_polar_control``), ``names``
    the backticked names of its ``Names:`` paragraph (up to the next blank line).
    """
    out, modules, names, in_names = [], None, [], False
    for line in markdown.splitlines() + [""]:
        m = _API_HEADING.match(line)
        if m:
            modules, in_names = re.findall(r"`([\w.]+)`", m.group(1)), False
        elif modules is not None and line.startswith("Names:"):
            names, in_names = [], True
        elif not line.strip() and in_names:
            out.append((modules, names))
            in_names = False
        if in_names:
            names.extend(re.findall(r"`([\w.]+)`", line))
    return out


def unresolved_api_names(sections, import_module=importlib.import_module):
    """Return ``["module: name", ...]`` for names none of their section's modules has."""
    bad = []
    for modules, names in sections:
        mods = [import_module(f"omni_polar_control.{m}") for m in modules]
        for name in names:
            if not any(_resolves(mod, name) for mod in mods):
                bad.append(f"{', '.join(modules)}: {name}")
    return bad


def _resolves(obj, dotted):
    for part in dotted.split("."):
        if not hasattr(obj, part):
            return False
        obj = getattr(obj, part)
    return True


def unnamed_controller_kinds(sections, kinds):
    named = {n for _, names in sections for n in names}
    return [k.name for k in kinds if f"ControllerKind.{k.name}" not in named]


def _core_api(ros):
    sections = api_sections(CORE_API.read_text(encoding="utf-8"))
    return [(m, n) for m, n in sections if any(x.startswith("nodes.") for x in m) == ros]


def test_core_api_lists_every_controller_kind():
    from omni_polar_control.core.types import ControllerKind

    assert "PLATFORM" in ControllerKind.__members__
    assert not unnamed_controller_kinds(_core_api(False), ControllerKind)


def test_core_api_names_exist_in_the_code():
    sections = _core_api(False)
    assert len(sections) > 15 and sum(len(n) for _, n in sections) > 80
    assert not unresolved_api_names(sections)


@pytest.mark.ros
def test_core_api_names_of_the_node_modules_exist_in_the_code():
    sections = _core_api(True)
    assert {m for ms, _ in sections for m in ms} >= {"nodes.wire", "nodes.conversions"}
    assert not unresolved_api_names(sections)


def test_the_core_api_checks_can_fail():
    from omni_polar_control.core.types import ControllerKind

    doc = ("### `core.types`, `core.errors`\n\nNames: `Measurement`, `ParameterError`,\n"
           "`LimitFlags.NO_SUCH_FLAG`, `no_such_name`, `ControllerKind.ROBUST`.\n\nText `x`.\n")
    sections = api_sections(doc)
    assert sections == [(["core.types", "core.errors"], [
        "Measurement", "ParameterError", "LimitFlags.NO_SUCH_FLAG", "no_such_name",
        "ControllerKind.ROBUST"])]
    assert unresolved_api_names(sections) == ["core.types, core.errors: LimitFlags.NO_SUCH_FLAG",
                                              "core.types, core.errors: no_such_name"]
    assert "PLATFORM" in unnamed_controller_kinds(sections, ControllerKind)
    assert "ROBUST" not in unnamed_controller_kinds(sections, ControllerKind)
