"""The project's Markdown documentation (README.md and docs/*.md) read as data: fenced code
blocks, the logical lines of their ``sh`` blocks as sh reads them, tables, relative links and
heading anchors. Pure Python (no quadsim, no DDS): the doc check (test_docs.py) and
test_ros2cli.py read the docs through it."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def doc_files(repo: Path = REPO) -> list[Path]:
    """README.md, then docs/*.md in name order."""
    return [repo / "README.md", *sorted((repo / "docs").glob("*.md"))]


def rel(path: Path, repo: Path = REPO) -> str:
    """``docs/node.md`` for a doc file of the repo (the name used in messages and test ids)."""
    return path.resolve().relative_to(repo.resolve()).as_posix()


# --------------------------------------------------------------------------------------------
# Fenced code blocks
# --------------------------------------------------------------------------------------------

_FENCE = re.compile(r"^(?P<indent> *)(?P<fence>`{3,}|~{3,})\s*(?P<info>[^`\s]*)[^`]*$")


@dataclass(frozen=True)
class Fence:
    """One fenced code block: its info string (``sh``, ``text``, ``python``, '' ...), the line
    number of its opening fence, and its content lines (number, text with the fence's
    indentation removed)."""

    lang: str
    lineno: int
    lines: tuple[tuple[int, str], ...]


def fenced_blocks(text: str) -> list[Fence]:
    """Every fenced block of ``text`` (CommonMark: ``` or ~~~, indented fences inside list items
    too; a block left open runs to the end of the text)."""
    out: list[Fence] = []
    open_: tuple[str, int, str, int] | None = None  # (fence, indent, lang, lineno)
    body: list[tuple[int, str]] = []
    for n, raw in enumerate(text.splitlines(), 1):
        if open_ is None:
            m = _FENCE.match(raw)
            if m and len(m["indent"]) < 4:
                open_ = (m["fence"], len(m["indent"]), m["info"], n)
                body = []
            continue
        fence, indent, lang, start = open_
        stripped = raw.strip()
        if stripped.startswith(fence[0] * len(fence)) and set(stripped) == {fence[0]}:
            out.append(Fence(lang, start, tuple(body)))
            open_ = None
            continue
        body.append((n, raw[indent:] if raw[:indent].strip() == "" else raw.lstrip()))
    if open_ is not None:
        out.append(Fence(open_[2], open_[3], tuple(body)))
    return out


def outside_fences(text: str) -> list[tuple[int, str]]:
    """The lines of ``text`` that are not in a fenced block (fences included in neither)."""
    inside: set[int] = set()
    for f in fenced_blocks(text):
        inside.add(f.lineno)
        inside.update(n for n, _ in f.lines)
        inside.add(f.lines[-1][0] + 1 if f.lines else f.lineno + 1)  # the closing fence
    return [(n, ln) for n, ln in enumerate(text.splitlines(), 1) if n not in inside]


# --------------------------------------------------------------------------------------------
# sh blocks: logical lines
# --------------------------------------------------------------------------------------------

SH_LANGS = ("sh",)


@dataclass(frozen=True)
class Line:
    """One logical line of a ```sh block."""

    lineno: int  # line number of its first physical line
    command: str  # continuations joined, the trailing comment stripped
    comment: str  # the trailing `# comment` ('' if none)
    block: int  # line number of the block's opening fence
    doc: str = ""  # the file, as rel() names it

    def where(self) -> str:
        return f"{self.doc or '?'}:{self.lineno}"


def split_comment(line: str) -> tuple[str, str]:
    """``cmd  # comment`` -> (``cmd``, ``comment``): the first ``#`` outside quotes that starts a
    word, as sh reads it."""
    quote = ""
    i = 0
    while i < len(line):
        c = line[i]
        if quote:
            if c == quote:
                quote = ""
            elif c == "\\" and quote == '"':
                i += 1
        elif c in "'\"":
            quote = c
        elif c == "\\":
            i += 1
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip(), line[i + 1 :].strip()
        i += 1
    return line.rstrip(), ""


def sh_lines(text: str, doc: str = "") -> list[Line]:
    """Every logical line of every ```sh block of ``text``: a backslash that ends a physical
    line continues it (as sh joins them), a trailing ``# comment`` is split off, blank lines
    and comment-only lines are dropped."""
    out: list[Line] = []
    for f in fenced_blocks(text):
        if f.lang not in SH_LANGS:
            continue
        pending: tuple[int, str] | None = None
        for n, raw in f.lines:
            start, acc = pending if pending is not None else (n, "")
            if raw.endswith("\\"):
                pending = (start, acc + raw[:-1])
                continue
            pending = None
            command, comment = split_comment(acc + raw)
            if command.strip():
                out.append(Line(start, command.strip(), comment, f.lineno, doc))
    return out


def doc_sh_lines(repo: Path = REPO) -> list[Line]:
    """The sh lines of every doc file, in order (README.md first)."""
    return [ln for p in doc_files(repo) for ln in sh_lines(p.read_text(), rel(p, repo))]


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------

_SEPARATOR_CELL = re.compile(r"^\s*:?-{3,}:?\s*$")


def table_cells(row: str) -> list[str]:
    """The cells of a table row, split on the ``|`` that are not escaped (``\\|``), the
    leading and trailing pipes dropped."""
    s = row.strip().removeprefix("|")
    if s.endswith("|") and not s.endswith("\\|"):
        s = s[:-1]
    return [c.strip() for c in re.split(r"(?<!\\)\|", s)]


def _is_row(line: str) -> bool:
    return line.lstrip().startswith("|")


def _is_separator(line: str) -> bool:
    return _is_row(line) and all(_SEPARATOR_CELL.match(c) for c in table_cells(line))


def table_problems(text: str) -> list[tuple[int, str]]:
    """(line, problem) for each malformed table of ``text`` (outside fenced blocks). A table is
    a header row, a separator row (``|---|``) of as many cells, then rows of as many cells. A
    ``|`` row that is not in a table (no header and separator before it) is an error; after a
    blank line that directly follows a table the message says that the blank line broke it."""
    problems: list[tuple[int, str]] = []
    lines = outside_fences(text)
    cols: int | None = None  # the current table's column count
    blank_after_table = False  # the line before was blank and directly followed a table
    prev = -1
    i = 0
    while i < len(lines):
        n, ln = lines[i]
        if n != prev + 1:  # a fenced block in between ends any table
            cols, blank_after_table = None, False
        prev = n
        if _is_row(ln) and cols is not None:
            if len(table_cells(ln)) != cols:
                problems.append((n, f"{len(table_cells(ln))} cells, the header has {cols}"))
            i += 1
            continue
        if _is_row(ln):
            nxt = lines[i + 1] if i + 1 < len(lines) and lines[i + 1][0] == n + 1 else None
            if nxt is not None and _is_separator(nxt[1]):
                cols = len(table_cells(ln))
                if len(table_cells(nxt[1])) != cols:
                    problems.append((nxt[0], f"the separator row is not of {cols} cells"))
                prev, blank_after_table = nxt[0], False
                i += 2
                continue
            problems.append(
                (
                    n,
                    "a table row after a blank line that ends the table above: the blank line "
                    "breaks the table and these rows render without a header"
                    if blank_after_table
                    else "a table row without a header row and a |---| separator row above it",
                )
            )
            while i + 1 < len(lines) and lines[i + 1][0] == prev + 1 and _is_row(lines[i + 1][1]):
                i += 1
                prev = lines[i][0]
            cols, blank_after_table = None, False
            i += 1
            continue
        blank_after_table = not ln.strip() and cols is not None
        cols = None
        i += 1
    return problems


# --------------------------------------------------------------------------------------------
# Links and anchors
# --------------------------------------------------------------------------------------------

_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_CODE_SPAN = re.compile(r"(`+)(?:.+?)\1")
_HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation gone (letters, digits,
    ``_``, ``-`` and spaces kept), spaces as ``-``."""
    s = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    s = s.replace("`", "").strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """The anchors of the headings of ``text`` (a repeated one as GitHub numbers it: -1, -2)."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    for _, ln in outside_fences(text):
        m = _HEADING.match(ln)
        if not m:
            continue
        s = slug(m[2])
        k = seen.get(s, 0)
        seen[s] = k + 1
        out.add(s if k == 0 else f"{s}-{k}")
    return out


def links(text: str) -> list[tuple[int, str]]:
    """(line, target) of every Markdown link and image outside fenced blocks and code spans."""
    out: list[tuple[int, str]] = []
    for n, ln in outside_fences(text):
        for m in _LINK.finditer(_CODE_SPAN.sub("", ln)):
            out.append((n, m[1]))
    return out


def link_problems(path: Path, repo: Path = REPO) -> list[tuple[int, str]]:
    """(line, problem) for each relative link of the doc at ``path`` whose file does not exist
    (in the repository) or whose ``#anchor`` is not a heading of that Markdown file."""
    text = path.read_text()
    problems: list[tuple[int, str]] = []
    for n, target in links(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:, ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path.resolve()
        if not dest.is_relative_to(repo.resolve()):
            problems.append((n, f"{target}: outside the repository"))
            continue
        if not dest.exists():
            problems.append((n, f"{target}: no such file ({rel(dest, repo)})"))
            continue
        if anchor and dest.suffix == ".md" and anchor not in anchors(dest.read_text()):
            problems.append((n, f"{target}: no heading with the anchor #{anchor} in {dest.name}"))
    return problems
