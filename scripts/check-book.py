#!/usr/bin/env python3
"""Checks the user guide (docs/book/), README.md and CHANGELOG.md.

  (a) every chapter SUMMARY.md links exists, and every .md under
      docs/book/src is in SUMMARY.md;
  (b) every relative link and image in the book's chapters, README.md and
      CHANGELOG.md resolves to an existing file or folder;
  (c) every #anchor in such a link resolves to a heading of the target
      file (mdBook's and GitHub's slugs: lowercase; characters other than
      letters, digits, spaces, hyphens and underscores dropped; spaces to
      hyphens; a repeated heading gets -1, -2, ...);
  (d) README.md is at most 200 lines;
  (e) every code block in the book is fenced and has a language tag (the
      chapters are compiled as rustdoc doctests, which test untagged and
      indented blocks as Rust);
  (f) every code block marked as a copy still matches its source. The line
      before the fence says what it copies:
        <!-- check-book: copy of examples/custom_law.rs -->
          the file, without its leading //! comment; hidden lines (`# ...`)
          at the block's start and end are the block's own;
        <!-- check-book: copy of src/lib.rs doc example -->
          the first code block of the file's //! documentation, exactly;
        <!-- check-book: copy of src/lib.rs doc example, hidden lines shown -->
          the same with rustdoc's hidden lines shown (for the README).

Prints each problem as FILE:LINE: message and exits 1 if there is any;
prints a one-line summary and exits 0 otherwise. Python 3, standard
library only:

  python3 scripts/check-book.py                  # check
  python3 scripts/check-book.py --update-copies  # rewrite the copies from their sources, then check
"""

import re
import sys
from pathlib import Path
from urllib.parse import unquote

ROOT = Path(__file__).resolve().parent.parent
BOOK_SRC = ROOT / "docs" / "book" / "src"
SUMMARY = BOOK_SRC / "SUMMARY.md"
README = ROOT / "README.md"
CHANGELOG = ROOT / "CHANGELOG.md"
README_MAX_LINES = 200

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})(.*)$")
HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$")
HTML_ID = re.compile(r"""<[^>]*\b(?:id|name)\s*=\s*["']([^"']+)["']""")
# [text](target "title") and ![alt](target); the text may hold one level
# of brackets and span lines, the target may not.
INLINE_LINK = re.compile(
    r"(!?)\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\(\s*(<[^>\n]*>|[^)\s]*)(?:\s+(?:\"[^\"\n]*\"|'[^'\n]*'))?\s*\)"
)
REFERENCE_DEFINITION = re.compile(r"^ {0,3}\[([^\]]+)\]:\s*(<[^>]*>|\S+)", re.M)
CODE_SPAN = re.compile(r"(`+)((?:(?!\n[ \t]*\n).)+?)\1", re.S)
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
COPY_MARKER = re.compile(
    r"^<!--\s*check-book:\s*copy of\s+(\S+)(\s+doc example)?(,\s*hidden lines shown)?\s*-->\s*$"
)
HIDDEN = re.compile(r"^\s*#(?: |$)")


class Problems:
    def __init__(self):
        self.items = []

    def add(self, path, line, message):
        self.items.append((path, line, message))

    def report(self):
        for path, line, message in self.items:
            print(f"{rel(path)}:{line}: {message}")


def rel(path):
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def read(path):
    return path.read_text(encoding="utf-8")


def blank_code(text):
    """The text with fenced blocks' lines and code spans blanked (same
    lines and offsets), and the list of fenced blocks: (opening line,
    info string, closed?)."""
    lines = text.split("\n")
    out = []
    blocks = []
    fence = None
    for number, line in enumerate(lines, 1):
        match = FENCE.match(line)
        if fence is None:
            if match and not (match.group(1)[0] == "`" and "`" in match.group(2)):
                fence = match.group(1)
                blocks.append([number, match.group(2).strip(), False])
                out.append("")
                continue
            out.append(line)
        else:
            if (
                match
                and match.group(1)[0] == fence[0]
                and len(match.group(1)) >= len(fence)
                and not match.group(2).strip()
            ):
                fence = None
                blocks[-1][2] = True
            out.append("")
    blanked = "\n".join(out)
    blanked = CODE_SPAN.sub(
        lambda m: m.group(1) + re.sub(r"[^\n]", "x", m.group(2)) + m.group(1), blanked
    )
    return blanked, blocks


def heading_text(raw):
    """A heading's rendered text, near enough for its slug."""
    text = re.sub(r"!?\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\([^)]*\)", r"\1", raw)
    text = re.sub(r"<[^>]+>", "", text)
    return text


def slug(text):
    text = heading_text(text).strip().lower()
    kept = "".join(c for c in text if c.isalnum() or c in " -_")
    return kept.replace(" ", "-")


_anchor_cache = {}


def anchors(path):
    """The anchors a markdown file defines: its headings' slugs and any
    HTML id."""
    path = path.resolve()
    if path in _anchor_cache:
        return _anchor_cache[path]
    text, _ = blank_code(read(path))
    found = set()
    counts = {}
    for line in text.split("\n"):
        match = HEADING.match(line)
        if match:
            base = slug(match.group(2))
            n = counts.get(base, 0)
            counts[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
        for html_id in HTML_ID.findall(line):
            found.add(html_id)
    _anchor_cache[path] = found
    return found


def line_of(text, offset):
    return text.count("\n", 0, offset) + 1


def links(path):
    """(line, target, is_image) of every inline link and reference
    definition outside code."""
    text, _ = blank_code(read(path))
    for match in INLINE_LINK.finditer(text):
        target = match.group(3)
        if target.startswith("<") and target.endswith(">"):
            target = target[1:-1]
        yield line_of(text, match.start()), target, bool(match.group(1))
    for match in REFERENCE_DEFINITION.finditer(text):
        target = match.group(2).strip("<>")
        yield line_of(text, match.start()), target, False


def check_links(path, problems, counts):
    for line, target, is_image in links(path):
        counts["links"] += 1
        if not target:
            problems.add(path, line, "a link with an empty target")
            continue
        if SCHEME.match(target) or target.startswith("//"):
            continue  # http:, https:, mailto:
        file_part, _, anchor = target.partition("#")
        file_part = unquote(file_part)
        if file_part:
            base = ROOT if file_part.startswith("/") else path.parent
            resolved = (base / file_part.lstrip("/")).resolve()
            if not resolved.exists():
                kind = "image" if is_image else "link"
                problems.add(path, line, f"{kind} target does not exist: {target}")
                continue
        else:
            resolved = path.resolve()
        if anchor:
            counts["anchors"] += 1
            if resolved.is_file() and resolved.suffix == ".md":
                if unquote(anchor) not in anchors(resolved):
                    problems.add(
                        path,
                        line,
                        f"no heading with the anchor #{anchor} in {rel(resolved)}",
                    )
            elif resolved.is_dir():
                problems.add(path, line, f"an anchor on a folder: {target}")


def check_code_blocks(path, problems, counts):
    raw = read(path).split("\n")
    _, blocks = blank_code(read(path))
    fenced = set()
    for opening, info, closed in blocks:
        counts["code blocks"] += 1
        if not info:
            problems.add(path, opening, "a fenced code block without a language tag")
        if not closed:
            problems.add(path, opening, "a fenced code block that is never closed")
    # The lines inside fences, so that indented lines there are not taken
    # for indented code blocks.
    inside = False
    fence = None
    for number, line in enumerate(raw, 1):
        match = FENCE.match(line)
        if not inside and match:
            inside, fence = True, match.group(1)
            fenced.add(number)
            continue
        if inside:
            fenced.add(number)
            if match and match.group(1)[0] == fence[0] and len(match.group(1)) >= len(fence) and not match.group(2).strip():
                inside = False
    # An indented code block: a line indented four spaces (or a tab) after
    # a blank line, not inside a fence and not continuing a list item.
    in_list = False
    previous_blank = True
    for number, line in enumerate(raw, 1):
        if number in fenced:
            previous_blank = False
            continue
        stripped = line.strip()
        if not stripped:
            previous_blank = True
            continue
        indented = line.startswith("    ") or line.startswith("\t")
        if re.match(r"^ {0,3}([-*+]|\d+[.)])[ \t]", line):
            in_list = True
        elif not indented and not line.startswith("  "):
            in_list = in_list and not previous_blank
        if indented and previous_blank and not in_list:
            problems.add(
                path,
                number,
                "an indented code block (rustdoc would test it as Rust): fence it with a language tag",
            )
        previous_blank = False


RUSTDOC_TAGS = {"rust", "no_run", "ignore", "should_panic", "compile_fail", "test_harness"}


def is_rust_info(info):
    """Whether rustdoc takes a block with this info string for Rust."""
    tags = [tag.strip() for tag in info.split(",") if tag.strip()]
    return all(tag in RUSTDOC_TAGS or tag.startswith("edition") for tag in tags)


def shown_line(line):
    """A rustdoc hidden line (`# code`, or a lone `#`) shown as code."""
    stripped = line.lstrip()
    indent = line[: len(line) - len(stripped)]
    if stripped.startswith("# "):
        return indent + stripped[2:]
    if stripped == "#":
        return ""
    return line


def copy_source(spec_path, doc_example, shown):
    """The lines a copy must hold, or an error message."""
    source = ROOT / spec_path
    if not source.is_file():
        return None, f"the copied file {spec_path} does not exist"
    lines = read(source).split("\n")
    if doc_example:
        start = None
        inside = False
        for i, line in enumerate(lines):
            if not line.startswith("//!"):
                break
            fence = re.match(r"^//!\s*```\s*([\w,-]*)\s*$", line)
            if not fence:
                continue
            if inside:
                inside = False  # the closing fence of another block
            elif is_rust_info(fence.group(1)):
                start = i
                break
            else:
                inside = True
        if start is None:
            return None, f"{spec_path} has no Rust code block in its //! documentation"
        body = []
        for line in lines[start + 1 :]:
            if not line.startswith("//!"):
                return None, f"{spec_path}: its doc example is never closed"
            text = line[4:] if line.startswith("//! ") else line[3:]
            if text.strip() == "```":
                break
            body.append(text)
        if shown:
            body = [shown_line(line) for line in body]
        return body, None
    i = 0
    while i < len(lines) and lines[i].startswith("//!"):
        i += 1
    while i < len(lines) and not lines[i].strip():
        i += 1
    body = lines[i:]
    while body and not body[-1].strip():
        body.pop()
    return body, None


def check_copies(path, problems, counts, update):
    """(f): the blocks marked as copies against their sources; with
    `update`, rewrite them. Returns whether the file was rewritten."""
    lines = read(path).split("\n")
    changed = False
    i = 0
    while i < len(lines):
        marker = COPY_MARKER.match(lines[i].strip())
        if not marker:
            i += 1
            continue
        counts["copies"] += 1
        spec, doc_example, shown = marker.group(1), bool(marker.group(2)), bool(marker.group(3))
        opening = i + 1
        fence = FENCE.match(lines[opening]) if opening < len(lines) else None
        if not fence:
            problems.add(path, i + 1, "a copy marker not followed by a fenced code block")
            i += 1
            continue
        closing = opening + 1
        while closing < len(lines):
            m = FENCE.match(lines[closing])
            if m and m.group(1)[0] == fence.group(1)[0] and len(m.group(1)) >= len(fence.group(1)) and not m.group(2).strip():
                break
            closing += 1
        body = lines[opening + 1 : closing]
        expected, error = copy_source(spec, doc_example, shown)
        if error:
            problems.add(path, i + 1, error)
            i = closing + 1
            continue
        if doc_example:
            prefix, suffix, core = [], [], body
        else:
            a = 0
            while a < len(body) and HIDDEN.match(body[a]):
                a += 1
            b = len(body)
            while b > a and HIDDEN.match(body[b - 1]):
                b -= 1
            prefix, core, suffix = body[:a], body[a:b], body[b:]
        if core != expected:
            if update:
                lines[opening + 1 : closing] = prefix + expected + suffix
                changed = True
                closing = opening + 1 + len(prefix) + len(expected) + len(suffix)
            else:
                differs = next(
                    (k for k, (x, y) in enumerate(zip(core, expected)) if x != y),
                    min(len(core), len(expected)),
                )
                problems.add(
                    path,
                    opening + 2 + len(prefix) + differs,
                    f"this copy of {spec}{' (doc example)' if doc_example else ''} differs from it "
                    "(python3 scripts/check-book.py --update-copies refreshes it)",
                )
        i = closing + 1
    if changed:
        path.write_text("\n".join(lines), encoding="utf-8")
        print(f"check-book: updated the copies in {rel(path)}")
    return changed


def summary_chapters(problems):
    """The chapter files SUMMARY.md links, with their lines."""
    text, _ = blank_code(read(SUMMARY))
    chapters = []
    for match in INLINE_LINK.finditer(text):
        target = match.group(3).strip("<>")
        line = line_of(text, match.start())
        if not target:
            problems.add(SUMMARY, line, f"a draft chapter without a file: [{match.group(2)}]()")
            continue
        chapters.append((line, target))
    return chapters


def main():
    update = "--update-copies" in sys.argv[1:]
    unknown = [a for a in sys.argv[1:] if a != "--update-copies"]
    if unknown:
        print(f"check-book: unknown argument {unknown[0]} (the one option is --update-copies)", file=sys.stderr)
        return 2
    problems = Problems()
    counts = {"links": 0, "anchors": 0, "code blocks": 0, "copies": 0}

    if not SUMMARY.exists():
        problems.add(SUMMARY, 1, "SUMMARY.md does not exist")
        problems.report()
        return 1

    # (a) SUMMARY.md against the files.
    listed = set()
    for line, target in summary_chapters(problems):
        file_part = unquote(target.partition("#")[0])
        chapter = (BOOK_SRC / file_part).resolve()
        listed.add(chapter)
        if not chapter.is_file():
            problems.add(SUMMARY, line, f"the chapter {target} does not exist")
    chapters = sorted(p for p in BOOK_SRC.rglob("*.md") if p.resolve() != SUMMARY.resolve())
    for chapter in chapters:
        if chapter.resolve() not in listed:
            problems.add(chapter, 1, "this chapter is not in SUMMARY.md")

    # (b), (c) links, images and anchors; (e) code blocks in the book.
    book_files = [SUMMARY] + chapters
    for path in book_files + [p for p in (README, CHANGELOG) if p.exists()]:
        check_links(path, problems, counts)
    for path in chapters:
        check_code_blocks(path, problems, counts)

    # (f) the copies of example code.
    for path in chapters + [p for p in (README,) if p.exists()]:
        check_copies(path, problems, counts, update)

    # (g) rustdoc compiles every chapter's Rust samples: each chapter and
    # the README is in src/lib.rs's user_guide list.
    lib = ROOT / "src" / "lib.rs"
    included = set(re.findall(r'= "\.\./([^"]+\.md)"', read(lib)))
    for path in chapters + [README]:
        if rel(path) not in included:
            problems.add(path, 1, f"not in src/lib.rs's user_guide list: its Rust samples would not be compiled")

    # (d) the README's length.
    if not README.exists():
        problems.add(README, 1, "README.md does not exist")
        readme_lines = 0
    else:
        readme_lines = len(read(README).splitlines())
        if readme_lines > README_MAX_LINES:
            problems.add(
                README,
                README_MAX_LINES + 1,
                f"README.md has {readme_lines} lines, more than {README_MAX_LINES}",
            )

    if problems.items:
        problems.report()
        print(f"check-book: {len(problems.items)} problem(s)", file=sys.stderr)
        return 1
    print(
        f"check-book: {len(chapters)} chapters, {counts['links']} links "
        f"({counts['anchors']} with anchors), {counts['code blocks']} code blocks "
        f"({counts['copies']} copies of example code), "
        f"README.md {readme_lines} lines: all good"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
