"""The `$ odinc ...` examples of README.md and docs/*.md: found, run, compared, rewritten.

    python docs/regenerate.py            # rewrite every example's output from the real one
    python docs/regenerate.py --check    # say which differ, change nothing (exit 1 if any)
    python docs/regenerate.py docs/x.md  # only these files

tests/system/test_docs.py runs the same examples with the same functions and compares, so
a change of output is one command away from true docs again. Every ``docs/*.md`` is picked
up, present and future.

How an example is written (an indented code block, or a fenced one)::

    $ cat m.yaml              <- a file the example uses: the lines below are its content,
    odinc: 1                     written into the example's directory before the next command
    ...
    $ odinc check m.yaml      <- a command: run in-process (Typer's CliRunner), the lines
    m.yaml: ok: m                below are what it prints, stdout and stderr as a terminal
      ...                        shows them
    (exit 1)                  <- the exit status, when it is not 0

An example agrees with its document when the output is the same line for line, or word for
word once the numbers below 1e-6 (round-off, whose last digits depend on the machine) are
levelled (:func:`same`). The examples of one file run in order in one fresh directory
holding ``missions/`` (the
shipped missions, read only), so that ``-o build`` and the files ``cat`` shows stay there.
An HTML comment ``<!-- slow: WHY -->`` before an example marks one that takes too long for
the default test run: ``python -m pytest --docs-slow`` and this script run it, the default
run reports it as skipped with WHY.
"""

from __future__ import annotations

import os
import re
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROMPT = re.compile(r"^(?P<indent> *)\$ (?P<command>.*?)\s*$")
EXIT = re.compile(r"^\(exit (\d+)\)$")
SLOW = re.compile(r"<!--\s*slow:\s*(?P<why>.*?)\s*-->")


@dataclass
class Example:
    """One ``$ COMMAND`` of a document: where it is and what the document shows.

    ``first``/``last`` are the 0-based line numbers of the shown output (``last`` exclusive;
    ``first == last`` when it shows none); ``shown`` is that output without the indent,
    the ``(exit N)`` line taken out into ``exit_code``."""

    doc: Path
    line: int  # 0-based line of the prompt
    indent: str
    command: str
    first: int
    last: int
    shown: list[str]
    exit_code: int = 0
    slow: str | None = None

    @property
    def argv(self) -> list[str]:
        return shlex.split(self.command)

    @property
    def kind(self) -> str:
        return self.argv[0] if self.argv else ""

    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line + 1}"


def documents() -> list[Path]:
    """README.md and every docs/*.md (sorted): the files whose examples are tested."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def examples(doc: Path) -> list[Example]:
    """The examples of one document, in order. A ``$`` line counts inside a fenced block or
    in an indented code block (four spaces or more beyond the text it belongs to; a list
    item's block is indented six)."""
    lines = doc.read_text(encoding="utf-8").split("\n")
    found: list[Example] = []
    fence = False
    slow: str | None = None
    i = 0
    while i < len(lines):
        text = lines[i]
        if text.lstrip().startswith("```"):
            fence = not fence
            i += 1
            continue
        mark = SLOW.search(text)
        if mark and not fence:
            slow = mark.group("why")
        m = PROMPT.match(text)
        if not m or (not fence and len(m.group("indent")) < 4):
            i += 1
            continue
        indent = m.group("indent")
        j = i + 1
        while j < len(lines):
            nxt = lines[j]
            if fence and nxt.lstrip().startswith("```"):
                break
            if PROMPT.match(nxt) and nxt.startswith(indent + "$"):
                break
            if nxt.strip() and not nxt.startswith(indent):
                break
            j += 1
        last = j
        while last > i + 1 and not lines[last - 1].strip():
            last -= 1  # trailing blank lines belong to the prose
        shown = [s[len(indent):] for s in lines[i + 1:last]]
        code = 0
        if shown and EXIT.match(shown[-1]):
            code = int(EXIT.match(shown[-1]).group(1))
            shown = shown[:-1]
        found.append(Example(doc, i, indent, m.group("command"), i + 1, last, shown, code, slow))
        slow = None
        i = j
    return found


@dataclass
class Run:
    """What an example printed (``lines``, stdout and stderr interleaved as on a terminal,
    trailing spaces dropped) and its exit status."""

    lines: list[str]
    exit_code: int
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def shown(self) -> list[str]:
        """The lines as the document should show them (with ``(exit N)``)."""
        return self.lines + ([f"(exit {self.exit_code})"] if self.exit_code else [])


class Workdir:
    """A fresh directory for one document's examples, holding ``missions`` (a link to the
    shipped missions). A context manager; the directory is removed on exit."""

    def __enter__(self) -> Path:
        self._tmp = tempfile.TemporaryDirectory(prefix="odinc-docs-")
        path = Path(self._tmp.name)
        os.symlink(ROOT / "missions", path / "missions")
        return path

    def __exit__(self, *exc) -> None:
        self._tmp.cleanup()


def run(example: Example, cwd: Path) -> Run:
    """Run one example in ``cwd``: ``cat`` writes the file the document shows, ``odinc``
    runs in-process with the environment's COLUMNS removed (odinc's output must not depend
    on it); anything else is an error (the document must say how to reproduce it)."""
    argv = example.argv
    if example.kind == "cat":
        if len(argv) != 2:
            raise ValueError(f"{example.where()}: `$ cat` takes one file name")
        target = cwd / argv[1]
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text("\n".join(example.shown) + "\n", encoding="utf-8")
        return Run(list(example.shown), 0)
    if example.kind != "odinc":
        raise ValueError(f"{example.where()}: only `$ odinc ...` and `$ cat FILE` examples "
                         f"can be run, not `{example.kind}`")
    from typer.testing import CliRunner

    from odinc.cli.app import app

    env = {"COLUMNS": None, "LINES": None, "ODINC_DEBUG": None}
    old = Path.cwd()
    start = time.perf_counter()
    try:
        os.chdir(cwd)
        result = CliRunner().invoke(app, argv[1:], env=env)
    finally:
        os.chdir(old)
    seconds = time.perf_counter() - start
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise RuntimeError(f"{example.where()}: `{example.command}` raised "
                           f"{type(result.exception).__name__}: {result.exception}")
    lines = [s.rstrip() for s in result.output.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    return Run(lines, result.exit_code, seconds)


def run_document(doc: Path, include_slow: bool = True):
    """Yield ``(example, run or None)`` for every example of ``doc`` in order, in one fresh
    directory; a slow example is run only with ``include_slow`` (else None)."""
    with Workdir() as cwd:
        for example in examples(doc):
            if example.slow and not include_slow and example.kind == "odinc":
                yield example, None
                continue
            yield example, run(example, cwd)


#: A number in an example's output (``-3.85``, ``1.7e-11``, ``0``).
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w.])")

#: Below this magnitude a number in an output is round-off (a leg end the shooting fit
#: reaches to 3e-9 m, an attitude error of 3e-21 deg): its digits depend on the machine's
#: floating point and libraries, so two such numbers count as the same.
ROUND_OFF = 1e-6


def _levelled(lines: list[str]) -> str:
    """The lines as one string of words, each number below :data:`ROUND_OFF` in magnitude
    replaced by ``~0``."""
    def level(m: re.Match) -> str:
        return "~0" if abs(float(m.group(0))) < ROUND_OFF else m.group(0)

    return NUMBER.sub(level, " ".join(" ".join(lines).split()))


def same(shown: list[str], real: list[str]) -> bool:
    """Whether an example's real output is what the document shows: line for line, or
    else word for word with the round-off numbers (:data:`ROUND_OFF`) levelled, so that a
    machine whose last bits differ still agrees with the document (a line may then break
    elsewhere).

    >>> same(["worst 3.36e-09 m;", "at most 3.31e-21 deg"], ["worst 4.1e-09 m; at most 0 deg"])
    True
    >>> same(["worst 0.335 m"], ["worst 0.336 m"])
    False
    """
    return shown == real or _levelled(shown) == _levelled(real)


def rewrite(doc: Path, results: list[tuple[Example, Run]]) -> int:
    """Write each example's real output into ``doc`` in place of the shown one; return how
    many changed. ``cat`` blocks are inputs and stay as they are."""
    lines = doc.read_text(encoding="utf-8").split("\n")
    changed = 0
    for example, result in sorted(results, key=lambda er: er[0].line, reverse=True):
        if example.kind == "cat":
            continue
        new = [(example.indent + s) if s else "" for s in result.shown()]
        if lines[example.first:example.last] != new:
            lines[example.first:example.last] = new
            changed += 1
    if changed:
        doc.write_text("\n".join(lines), encoding="utf-8")
    return changed


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(ROOT))
    check = "--check" in argv
    named = [Path(a).resolve() for a in argv if not a.startswith("--")]
    total = differ = 0
    for doc in named or documents():
        results = []
        for example, result in run_document(doc):
            total += 1
            if not same(example.shown + ([f"(exit {example.exit_code})"] if example.exit_code
                                         else []), result.shown()):
                differ += 1
                print(f"{example.where()}: differs: $ {example.command}")
            results.append((example, result))
            if result.seconds > 2:
                print(f"{example.where()}: took {result.seconds:.1f} s: $ {example.command}")
        if not check:
            rewrite(doc, results)
    print(f"{total} examples, {differ} {'differ' if check else 'rewritten'}")
    return 1 if check and differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
