"""Every ``$ odinc ...`` example of README.md and docs/*.md is run and compared with what
the document shows (issue #24): the functions of docs/regenerate.py find and run them, and
``python docs/regenerate.py`` rewrites the documents from the real output when it changes.

One test per document runs its examples in order in a fresh directory (the files the
document ``cat``\\ s are written from the document); each example's output must equal the
shown one line for line (or word for word, numbers below 1e-6 being round-off:
``regenerate.same``), its exit status the shown ``(exit N)``, and no line may be wider
than 100 columns. An example marked ``<!-- slow: WHY -->`` runs with ``--docs-slow``;
without it, it is reported as skipped, with WHY, never silently.

The bad-input corpus of tests/system/test_bad_input.py goes through ``odinc check`` here
too, for the same width rule on stderr.
"""

from __future__ import annotations

import sys

import pytest
from conftest import ROOT, OdincRunner

from odinc.cli.app import app
from odinc.cli.text import _HEAD

sys.path.insert(0, str(ROOT / "docs"))
import regenerate

WIDTH = 100
DOCS = regenerate.documents()


def test_every_document_is_found_and_the_docs_have_enough_examples():
    """README.md and every docs/*.md, including ones added later; at least 25 examples of
    odinc, each command at least once."""
    assert ROOT / "README.md" in DOCS and len(DOCS) >= 6
    commands = [e for d in DOCS for e in regenerate.examples(d) if e.kind == "odinc"]
    assert len(commands) >= 25
    assert {e.argv[1] for e in commands} >= {"check", "table", "plan", "compile", "simulate",
                                              "verify"}


@pytest.mark.parametrize("doc", DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_the_examples_print_what_the_document_shows(doc, request):
    slow = request.config.getoption("--docs-slow")
    skipped, failures = [], []
    for example, result in regenerate.run_document(doc, include_slow=slow):
        if result is None:
            skipped.append(f"{example.where()}: {example.slow}")
            continue
        wide = [s for s in result.lines if len(s) > WIDTH]
        if wide:
            failures.append(f"{example.where()}: $ {example.command}: {len(wide)} lines over "
                            f"{WIDTH} columns, e.g.\n{wide[0]}")
        if not regenerate.same(example.shown + (
                [f"(exit {example.exit_code})"] if example.exit_code else []), result.shown()):
            failures.append(f"{example.where()}: $ {example.command}: the output differs "
                            "(python docs/regenerate.py rewrites it):\n"
                            + _diff(example.shown, result.shown()))
    assert not failures, "\n\n".join(failures)
    if skipped:
        pytest.skip("slow examples not run (python -m pytest --docs-slow runs them): "
                    + "; ".join(skipped))


def _diff(shown: list[str], real: list[str]) -> str:
    import difflib

    return "\n".join(difflib.unified_diff(shown, real, "document", "real", lineterm="", n=1))


def test_the_parser_reads_prompts_outputs_exit_codes_and_slow_marks(tmp_path, monkeypatch):
    doc = tmp_path / "x.md"
    doc.write_text("Prose.\n\n    $ cat m.yaml\n    a: 1\n    $ odinc check m.yaml\n    out\n"
                   "      more\n    (exit 2)\n\nProse `$ odinc inline` is no example.\n\n"
                   "<!-- slow: it takes long -->\n\n```console\n$ odinc table x.yaml\nrow\n```\n")
    monkeypatch.setattr(regenerate, "ROOT", tmp_path)
    found = regenerate.examples(doc)
    assert [(e.command, e.shown, e.exit_code, e.slow) for e in found] == [
        ("cat m.yaml", ["a: 1"], 0, None),
        ("odinc check m.yaml", ["out", "  more"], 2, None),
        ("odinc table x.yaml", ["row"], 0, "it takes long")]
    run = regenerate.Run(["new", "lines"], 1)
    assert regenerate.rewrite(doc, [(found[1], run)]) == 1
    assert "    $ odinc check m.yaml\n    new\n    lines\n    (exit 1)\n\nProse" in doc.read_text()


def test_no_line_of_the_bad_input_corpus_is_wider_than_100_columns(tmp_path, monkeypatch):
    """Each bad file of tests/system/test_bad_input.py through ``odinc check m.yaml``: the
    problems go to stderr fitted to 100 columns, each first line still located."""
    from test_bad_input import PARSE_CASES, PLAN_CASES, _marked

    monkeypatch.chdir(tmp_path)
    runner = OdincRunner()
    wide, unlocated = [], []
    for case in PARSE_CASES + PLAN_CASES:
        raw, _, _ = _marked(case.text)
        (tmp_path / "m.yaml").write_bytes(raw)
        r = runner.invoke(app, ["check", "m.yaml"])
        assert r.exit_code in (1, 2), (case.id, r.output)
        # A line may be wider only when it is its locatable head alone (FILE:LINE:COL:
        # field: and one word), which is never broken: the deep-nesting case's field path
        # is 63 levels of [0].
        wide += [(case.id, s) for s in r.physical.stderr.splitlines()
                 if len(s) > WIDTH and (_HEAD.match(s) is None or _HEAD.match(s).end() < len(s))]
        unlocated += [(case.id, s) for s in r.physical.stderr.splitlines()
                      if not s.startswith(("m.yaml:", " "))]
    assert not wide and not unlocated, (wide + unlocated)[:5]


def test_the_readme_is_a_guide_of_at_most_25_kb():
    """Issue #24: the README is the user's guide (≤ 25 KB); narratives go to docs/."""
    assert (ROOT / "README.md").stat().st_size <= 25_000


def test_round_off_numbers_compare_equal_and_real_differences_do_not():
    """docs/regenerate.py's doctests (docs/ is outside the doctest paths), and more."""
    import doctest

    assert doctest.testmod(regenerate).failed == 0
    assert regenerate.same(["a 1e-07", "b"], ["a 2e-09 b"])
    assert not regenerate.same(["a 1e-05"], ["a 2e-05"])
    assert not regenerate.same(["legs[0]"], ["legs[1]"])
    assert not regenerate.same(["x"], ["x", "(exit 1)"])


def test_status_lines_are_never_broken_however_long_the_path_and_name(tmp_path):
    """A status line a script greps (check's ``FILE: STATUS: NAME``, compile's and
    simulate's ``NAME: ...``, verify's ``FILE: ok: NAME``) is printed whole: here 147 to
    200 columns, the path and the name at their longest; the lines below it fit 100."""
    name = "n" * 64  # the longest name a mission may have
    path = tmp_path / ("p" * 120 + ".yaml")
    path.write_text(f"odinc: 1\nname: {name}\nvehicle: odin\ndiscretise: {{method: impulse}}\n"
                    "legs: [{kind: translate, delta_m: [5, 0, 0], duration_s: 3}]\n")
    runner = OdincRunner()
    check = runner.invoke(app, ["check", str(path)]).physical
    assert check.exit_code == 1 and check.stdout.splitlines()[0] == f"{path}: cannot be flown: {name}"
    out = tmp_path / "o"
    compiled = runner.invoke(app, ["compile", str(path), "-o", str(out), "--allow-saturation"]).physical
    assert compiled.exit_code == 0, compiled.output
    assert compiled.stdout.splitlines()[0] == f"{name}: 5.7 s, 6 knots, 2 plateaus"
    flown = runner.invoke(app, ["simulate", str(path)]).physical
    head = flown.stdout.splitlines()[0]
    assert head.startswith(f"{name}: pwc control (impulse schedule), ") and head.endswith(" s)")
    assert max(len(s) for s in flown.stdout.splitlines()[1:]) <= WIDTH
    verified = runner.invoke(app, ["verify", str(out / f"{name}.manifest.json")]).physical
    assert verified.stdout.splitlines()[0] == f"{out / name}.manifest.json: ok: {name}"
