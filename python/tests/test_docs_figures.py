"""The user guide's Python chapter (docs/book/src/python.md) against a run.

Every ```python block of the chapter that is followed by an output block (a
```text block whose line before says ``<!-- output: ... -->``) is run as a
script in a fresh folder, and what it prints must be that block, line for
line: no figure of the chapter can drift from what the code does. The quick
start is python/tests/quickstart.py (the chapter's copy of it is marked
``<!-- check-book: copy of python/tests/quickstart.py -->``); its run is
test_sweeps_and_quickstart.py's. The helpers here are that test's too.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import pathlib
import re
import subprocess
import sys
from typing import Optional

import pytest

from conftest import REPO

CHAPTER = REPO / "docs" / "book" / "src" / "python.md"
QUICKSTART = "python/tests/quickstart.py"

FENCE = re.compile(r"^ {0,3}(`{3,})\s*([^`]*)$")
OUTPUT_MARKER = re.compile(r"^<!--\s*output\b.*-->$")
COPY_MARKER = re.compile(r"^<!--\s*check-book:\s*copy of\s+(\S+)\s*-->$")
HEADING = re.compile(r"^#{1,6}\s+(.*)$")


@dataclasses.dataclass
class Block:
    """A fenced code block of the chapter."""

    language: str
    text: str
    #: The line of its opening fence (1-based).
    line: int
    #: The line right before the fence, stripped ('' when blank).
    before: str
    #: The heading it is under.
    section: str


@dataclasses.dataclass
class Example:
    """A python block and the output the chapter says it prints."""

    code: Block
    output: Block
    #: The file the code is a copy of (check-book's marker), if any.
    copy_of: Optional[str]

    @property
    def name(self) -> str:
        slug = re.sub(r"[^a-z0-9]+", "-", self.code.section.lower()).strip("-")
        return f"{slug}-line-{self.code.line}"

    @property
    def expected(self) -> list[str]:
        return self.output.text.split("\n")


def blocks(path: pathlib.Path = CHAPTER) -> list[Block]:
    """Every fenced block of a markdown file, in order."""
    lines = path.read_text(encoding="utf-8").split("\n")
    found: list[Block] = []
    section = ""
    i = 0
    while i < len(lines):
        heading = HEADING.match(lines[i])
        if heading:
            section = heading.group(1)
        opening = FENCE.match(lines[i])
        if not opening:
            i += 1
            continue
        fence, language = opening.group(1), opening.group(2).strip()
        j = i + 1
        while j < len(lines) and not (lines[j].strip().startswith(fence) and not lines[j].strip().strip("`")):
            j += 1
        assert j < len(lines), f"{path.name}:{i + 1}: a code block that is never closed"
        found.append(
            Block(
                language=language,
                text="\n".join(lines[i + 1 : j]),
                line=i + 1,
                before=lines[i - 1].strip() if i > 0 else "",
                section=section,
            )
        )
        i = j + 1
    return found


def examples(path: pathlib.Path = CHAPTER) -> list[Example]:
    """Each output block with the python block before it."""
    found: list[Example] = []
    code: Optional[Block] = None
    for block in blocks(path):
        if block.language == "python":
            code = block
        elif OUTPUT_MARKER.match(block.before):
            assert block.language == "text", f"{path.name}:{block.line}: an output block must be ```text"
            assert code is not None, f"{path.name}:{block.line}: an output block with no python block before it"
            copy = COPY_MARKER.match(code.before)
            found.append(Example(code=code, output=block, copy_of=copy.group(1) if copy else None))
            code = None  # one output per example
    return found


def example_copying(source: str) -> Example:
    """The example whose code is the chapter's copy of `source`."""
    (example,) = [e for e in examples() if e.copy_of == source]
    return example


def compare(printed: str, example: Example) -> None:
    """`printed` must be the example's output block, line for line."""
    got = printed.rstrip("\n").split("\n")
    if got != example.expected:
        diff = "\n".join(
            difflib.unified_diff(example.expected, got, "the chapter says", "the run printed", lineterm="")
        )
        pytest.fail(
            f"{CHAPTER.relative_to(REPO)}:{example.output.line}: the output differs from a run "
            f"(update the chapter, or the code):\n{diff}"
        )


RUN = [e for e in examples() if e.copy_of is None] if CHAPTER.is_file() else []


def test_the_chapter_has_its_examples():
    assert CHAPTER.is_file(), CHAPTER
    assert example_copying(QUICKSTART)
    assert len(RUN) >= 5, [e.name for e in RUN]


def test_every_block_has_a_language_and_every_python_block_parses():
    for block in blocks():
        assert block.language, f"python.md:{block.line}: a code block without a language tag"
        if block.language == "python":
            ast.parse(block.text, filename=f"python.md:{block.line}")


def test_the_quickstart_in_the_chapter_is_quickstart_py():
    source = (REPO / QUICKSTART).read_text(encoding="utf-8").rstrip("\n")
    assert example_copying(QUICKSTART).code.text == source


@pytest.mark.parametrize("example", RUN, ids=[e.name for e in RUN])
def test_an_example_prints_what_the_chapter_says(example, tmp_path):
    script = tmp_path / "example.py"
    script.write_text(example.code.text + "\n", encoding="utf-8")
    done = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"python.md:{example.code.line}: the example failed:\n{done.stderr}"
    compare(done.stdout, example)
