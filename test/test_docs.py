"""The repository explains itself: nothing points outside it, cited equations are explained.

Every equation number the code cites has a heading in docs/theory.md. ROS-free and fast
(``git grep`` and regular expressions). The grep tests need a git checkout (CI has one) and
skip only when there is none.
"""

import pathlib
import re
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
THEORY = REPO / "docs" / "theory.md"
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
