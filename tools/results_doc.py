"""Sections of docs/results.md: each generator owns one, between its markers.

A section is the text between the lines ``<!-- BEGIN name -->`` and
``<!-- END name -->``. A generator (``tools/results_table.py``, a benchmark)
writes only its own section: replaced where it is, appended at the end when
the file has none yet; the rest of the file stays byte for byte. So several
generators, and hand-written sections, share the one file.

Scripts outside the package (tools/, benchmarks/) import it after putting the
repository root on ``sys.path``::

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    from tools.results_doc import write_section

No dependency beyond the standard library, so the ROS-free tests cover it.
"""

import pathlib
import re

BEGIN = "<!-- BEGIN {name} -->"
END = "<!-- END {name} -->"
#: Title of a results file that does not exist yet.
DEFAULT_HEADER = (
    "# Results\n"
    "\n"
    "Each section below sits between `<!-- BEGIN name -->` and `<!-- END name -->`\n"
    "markers; the script that writes a section (named in it) replaces only that\n"
    "section and leaves the rest of this file alone (`tools/results_doc.py`).\n"
)

_NAME = re.compile(r"[a-z0-9][a-z0-9._-]*\Z")
# A marker is a whole line; anything else that mentions BEGIN/END is plain text.
_MARKER = re.compile(r"<!-- (BEGIN|END) (\S+) -->")


class SectionError(ValueError):
    """The markers of a results file do not pair up.

    Parameters
    ----------
    where : str
        The file (or ``"<text>"``) and line number, e.g. ``"docs/results.md:12"``.
    why : str
        What is wrong, e.g. ``"END a without its BEGIN"``.
    """

    def __init__(self, where, why):
        self.where = where
        self.why = why
        super().__init__(f"{where}: {why}")


def _check_name(name):
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(
            f"name={name!r}: a section name is lower-case letters, digits, '.', '_' "
            "or '-', starting with a letter or digit")


def sections(text, source="<text>"):
    """Find every section of a results file.

    Parameters
    ----------
    text : str
        The whole file.
    source : str
        Named in error messages.

    Returns
    -------
    dict of str to (int, int)
        Section name -> (index of the first line after its BEGIN line, index
        of its END line), line indices into ``text.splitlines(keepends=True)``;
        in file order.

    Raises
    ------
    SectionError
        A BEGIN without its END, an END without its BEGIN, a BEGIN inside
        another section, or a name used twice.
    """
    found = {}
    open_name, open_line = None, None
    for i, line in enumerate(text.splitlines()):
        m = _MARKER.fullmatch(line.strip())
        if not m:
            continue
        kind, name = m.groups()
        where = f"{source}:{i + 1}"
        if kind == "BEGIN":
            if open_name is not None:
                raise SectionError(where, f"BEGIN {name} inside section {open_name} "
                                          f"(opened on line {open_line + 1}, no END yet)")
            if name in found:
                raise SectionError(where, f"section {name} appears twice")
            open_name, open_line = name, i
        else:
            if open_name is None:
                raise SectionError(where, f"END {name} without its BEGIN")
            if name != open_name:
                raise SectionError(where, f"END {name} closes section {open_name} "
                                          f"(opened on line {open_line + 1})")
            found[name] = (open_line + 1, i)
            open_name = None
    if open_name is not None:
        raise SectionError(f"{source}:{open_line + 1}",
                           f"BEGIN {open_name} has no END before the end of the file")
    return found


def get_section(text, name, source="<text>"):
    """Return the body of section ``name`` (without its markers), or None if absent.

    Raises
    ------
    SectionError
        Markers that do not pair up (see `sections`).
    """
    _check_name(name)
    span = sections(text, source).get(name)
    if span is None:
        return None
    lines = text.splitlines(keepends=True)
    return "".join(lines[span[0]:span[1]])


def set_section(text, name, body, source="<text>"):
    """Return ``text`` with section ``name`` holding ``body``.

    Parameters
    ----------
    text : str
        The whole file ("" for a new one).
    name : str
        Section name: lower-case letters, digits, ``.``, ``_``, ``-``.
    body : str
        The section's Markdown, without markers; must not contain a marker line.
    source : str
        Named in error messages.

    Returns
    -------
    str
        ``text`` with the lines between the section's markers replaced by
        ``body``, or, when there is no such section, ``text`` with the section
        appended after one blank line. Every other line is unchanged.

    Raises
    ------
    ValueError
        A bad ``name``, or a ``body`` with a marker line in it.
    SectionError
        Markers in ``text`` that do not pair up (see `sections`).
    """
    _check_name(name)
    if any(_MARKER.fullmatch(line.strip()) for line in body.splitlines()):
        raise ValueError("body: must not contain section markers")
    spans = sections(text, source)
    body = body.strip("\n") + "\n"
    lines = text.splitlines(keepends=True)
    if name in spans:
        first, end = spans[name]
        return "".join(lines[:first]) + body + "".join(lines[end:])
    head = text
    if head and not head.endswith("\n"):
        head += "\n"
    if head and not head.endswith("\n\n"):
        head += "\n"
    return head + BEGIN.format(name=name) + "\n" + body + END.format(name=name) + "\n"


def write_section(path, name, body, header=DEFAULT_HEADER):
    """Write section ``name`` of the results file at ``path``, leaving the rest.

    Parameters
    ----------
    path : str or pathlib.Path
        The results file, e.g. ``docs/results.md``; created (with ``header``
        on top) when missing.
    name, body : str
        As in `set_section`.
    header : str
        The start of a file that does not exist yet.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError, SectionError
        As `set_section`; the file is left as it was.
    """
    path = pathlib.Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else header
    new = set_section(text, name, body, source=str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(new, encoding="utf-8")
    return path


def rows_except(path, name, label):
    """Return the table rows of section ``name`` in ``path`` whose first cell is not ``label``.

    For a benchmark that keeps one row per label (each run of another code
    adds or replaces its own): the table's head and separator lines are left
    out, and so is everything that is not a table row. A missing file or
    section has no rows.

    Returns
    -------
    list of str
        The rows, in file order.
    """
    path = pathlib.Path(path)
    body = get_section(path.read_text(encoding="utf-8"), name, str(path)) \
        if path.exists() else None
    lines = (body or "").splitlines()
    heads = {i - 1 for i, ln in enumerate(lines) if ln.startswith("|---")}
    return [ln for i, ln in enumerate(lines)
            if ln.startswith("| ") and i not in heads
            and ln.split("|")[1].strip() != label]


def write_labelled_row(path, name, title, intro, head, label, row):
    """Write section ``name`` as one table with a row per label, ``row`` being ``label``'s.

    The section is ``title``, ``intro``, then the table ``head`` with the rows
    of the other labels as they were (`rows_except`) and ``row`` last.

    Returns
    -------
    pathlib.Path
        ``path`` (as `write_section`).
    """
    rows = rows_except(path, name, label)
    sep = "|---" * (head.count("|") - 1) + "|"
    return write_section(path, name, "\n".join([title, "", intro, "", head, sep, *rows, row]))
