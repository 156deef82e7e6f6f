"""tools/results_doc: a generator's section is replaced or appended, nothing else moves."""

import pytest

from tools.results_doc import (
    DEFAULT_HEADER,
    SectionError,
    get_section,
    rows_except,
    sections,
    set_section,
    write_section,
)

DOC = (
    "# Results\n"
    "\n"
    "intro text\n"
    "\n"
    "<!-- BEGIN alpha -->\n"
    "## Alpha\n"
    "old alpha\n"
    "<!-- END alpha -->\n"
    "\n"
    "hand-written text between sections\n"
    "\n"
    "<!-- BEGIN beta -->\n"
    "## Beta\n"
    "beta body\n"
    "<!-- END beta -->\n"
    "trailing text\n"
)


def test_sections_lists_both_in_order():
    # Lines (0-based): BEGIN alpha on 4, its body 5-6, END on 7; BEGIN beta on 11, END on 14.
    assert sections(DOC) == {"alpha": (5, 7), "beta": (12, 14)}


def test_replace_changes_only_that_section():
    new = set_section(DOC, "alpha", "## Alpha\nnew alpha\nsecond line\n")
    # Only alpha's body differs: the same text with those lines swapped, byte for byte.
    assert new == DOC.replace("## Alpha\nold alpha\n", "## Alpha\nnew alpha\nsecond line\n")
    assert get_section(new, "alpha") == "## Alpha\nnew alpha\nsecond line\n"
    assert get_section(new, "beta") == "## Beta\nbeta body\n"


def test_replace_twice_is_stable():
    once = set_section(DOC, "beta", "b2")
    assert set_section(once, "beta", "b2") == once
    assert get_section(once, "beta") == "b2\n"


def test_append_new_section_at_end():
    new = set_section(DOC, "gamma", "## Gamma\ng\n")
    assert new.startswith(DOC)  # nothing above moved
    assert new[len(DOC):] == "\n<!-- BEGIN gamma -->\n## Gamma\ng\n<!-- END gamma -->\n"
    assert list(sections(new)) == ["alpha", "beta", "gamma"]


def test_append_to_text_without_trailing_newline():
    assert set_section("# T", "x", "body") == (
        "# T\n\n<!-- BEGIN x -->\nbody\n<!-- END x -->\n")


def test_get_missing_section_is_none():
    assert get_section(DOC, "gamma") is None


@pytest.mark.parametrize("text, why", [
    ("<!-- BEGIN a -->\nx\n", "BEGIN a has no END"),
    ("x\n<!-- END a -->\n", "END a without its BEGIN"),
    ("<!-- BEGIN a -->\n<!-- BEGIN b -->\n<!-- END b -->\n<!-- END a -->\n",
     "BEGIN b inside section a"),
    ("<!-- BEGIN a -->\n<!-- END b -->\n", "END b closes section a"),
    ("<!-- BEGIN a -->\n<!-- END a -->\n<!-- BEGIN a -->\n<!-- END a -->\n",
     "section a appears twice"),
])
def test_malformed_markers_raise_with_line(text, why):
    with pytest.raises(SectionError, match=why) as info:
        set_section(text, "other", "body", source="doc.md")
    assert str(info.value).startswith("doc.md:")
    assert isinstance(info.value, ValueError)


def test_malformed_file_is_left_unchanged(tmp_path):
    path = tmp_path / "results.md"
    bad = "# R\n<!-- BEGIN a -->\nno end\n"
    path.write_text(bad, encoding="utf-8")
    with pytest.raises(SectionError, match=r"results\.md:2: BEGIN a has no END"):
        write_section(path, "b", "body")
    assert path.read_text(encoding="utf-8") == bad


@pytest.mark.parametrize("name", ["", "Upper", "has space", "-lead", None])
def test_bad_name_names_the_argument(name):
    with pytest.raises(ValueError, match="name="):
        set_section(DOC, name, "body")


def test_body_with_marker_is_refused():
    with pytest.raises(ValueError, match="body"):
        set_section(DOC, "alpha", "x\n<!-- END alpha -->\n")


def test_write_section_creates_then_replaces(tmp_path):
    path = tmp_path / "docs" / "results.md"
    write_section(path, "one", "first")
    assert path.read_text(encoding="utf-8") == (
        DEFAULT_HEADER + "\n<!-- BEGIN one -->\nfirst\n<!-- END one -->\n")
    write_section(path, "two", "second")
    write_section(path, "one", "first again")
    text = path.read_text(encoding="utf-8")
    assert get_section(text, "one") == "first again\n"
    assert get_section(text, "two") == "second\n"
    assert list(sections(text)) == ["one", "two"]


def test_rows_except_keeps_the_other_labels_rows(tmp_path):
    path = tmp_path / "results.md"
    assert rows_except(path, "bench", "a") == []  # no file yet
    write_section(path, "bench", "## Bench\n\nintro\n\n| code | x |\n|---|---|\n"
                                 "| a | 1 |\n| b | 2 |\n\ntrailing text\n")
    assert rows_except(path, "bench", "a") == ["| b | 2 |"]
    assert rows_except(path, "bench", "c") == ["| a | 1 |", "| b | 2 |"]
    assert rows_except(path, "other", "a") == []  # no such section


def test_write_labelled_row_replaces_its_own_row_last(tmp_path):
    from tools.results_doc import write_labelled_row

    path = tmp_path / "results.md"
    for label, x in (("a", 1), ("b", 2), ("a", 3)):
        write_labelled_row(path, "bench", "## Bench", "intro", "| code | x |", label,
                           f"| {label} | {x} |")
    body = get_section(path.read_text(), "bench")
    assert body == "## Bench\n\nintro\n\n| code | x |\n|---|---|\n| b | 2 |\n| a | 3 |\n"
