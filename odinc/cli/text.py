"""The text of human output: 100 columns, its heads unbroken, the shared summary pieces
and the error report on the terminal."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import re

import typer


def plural(count: int, noun: str, plural_form: str | None = None) -> str:
    """``"1 leg"``, ``"2 legs"``."""
    return f"{count} {noun if count == 1 else (plural_form or noun + 's')}"


#: The widest line of human (text) output; longer ones are wrapped with an indent.
TEXT_WIDTH = 100


#: A line's locatable head: the leading words that end in a colon (``FILE:LINE:COL:``,
#: ``legs[2].kind:``, ``ok:``) and the word after them. It is never broken, whatever the
#: width, so that ``grep 'FILE: ok: NAME'`` and an editor's jump to FILE:LINE:COL work.
_HEAD = re.compile(r"^( *(?:\S*: +)+\S*)")


def fit(text: str, width: int = TEXT_WIDTH) -> str:
    """Human output with every line at most ``width`` columns where it can be: a longer line
    is broken at spaces, its continuation lines indented by four more spaces than the line.
    The line's head (:data:`_HEAD`) stays on its first line, however long the path in it.

    >>> print(fit("f.yaml:3:5: legs[0].kind: " + "word " * 30, 40))
    f.yaml:3:5: legs[0].kind: word word word
        word word word word word word word
        word word word word word word word
        word word word word word word word
        word word word word word word
    >>> fit("/a/very/long/path/" + "x" * 100 + ".yaml: ok: name", 40).count(chr(10))
    0
    """
    import textwrap

    out = []
    for line in text.split("\n"):
        if len(line) <= width:
            out.append(line)
            continue
        indent = " " * (len(line) - len(line.lstrip(" ")) + 4)
        head = _HEAD.match(line)
        glued = line
        if head:  # the head's spaces made unbreakable for textwrap, restored below
            glued = head.group(1).replace(" ", "\0") + line[head.end():]
        out += [part.replace("\0", " ") for part in
                textwrap.wrap(glued, width, subsequent_indent=indent, break_long_words=False,
                              break_on_hyphens=False, drop_whitespace=True)]
    return "\n".join(out)


def echo(text: str = "", *, err: bool = False, nl: bool = True, status: bool = False) -> None:
    """``typer.echo`` of human output, fitted to :data:`TEXT_WIDTH` columns (:func:`fit`).

    With ``status``, the first line is a status line (``FILE: cannot be flown: NAME``,
    ``NAME: pwc control ...``) that scripts grep: it is printed whole, however long its
    path or name, and only the lines after it are fitted."""
    if status:
        first, _, rest = text.partition("\n")
        text = first + ("\n" + fit(rest) if rest else "")
        typer.echo(text, err=err, nl=nl)
        return
    typer.echo(fit(text), err=err, nl=nl)


def echo_errors(lines: list[str], unshown: int = 0) -> None:
    """Error lines on stderr, each fitted to 100 columns (:func:`fit`), at most
    :data:`odinc.errors.MAX_ERROR_LINES` lines on the terminal in all (issue #25: a long
    message continued on indented lines counts each of them): the messages that fit whole,
    then one ``odinc: ... and N more lines not shown``. ``unshown`` more messages were
    never formatted (problems past the first MAX_ERROR_LINES) and count in N."""
    from odinc.errors import MAX_ERROR_LINES

    texts = [fit(line) for line in lines]
    heights = [t.count("\n") + 1 for t in texts]
    if unshown == 0 and sum(heights) <= MAX_ERROR_LINES:
        shown = len(texts)
    else:
        shown, used = 0, 0
        while shown < len(texts) and used + heights[shown] <= MAX_ERROR_LINES - 1:
            used += heights[shown]
            shown += 1
        if shown == 0 and texts:  # one message taller than the report: its head, cut
            texts[0] = "\n".join(texts[0].split("\n")[:MAX_ERROR_LINES - 1])
            shown = 1
    for text in texts[:shown]:
        typer.echo(text, err=True)
    rest = len(texts) - shown + unshown
    if rest:
        typer.echo(f"odinc: ... and {rest} more lines not shown (fix the ones above first)",
                   err=True)


def wrote_line(path) -> str:
    """How every command announces a file it wrote (stdout, text output only), on one line
    whatever the name holds (``errors.printable``)."""
    from odinc.errors import printable

    return f"  wrote {printable(str(path))}"


def schedule_note(compiled) -> str:
    """How the upload schedule was made, for a summary line: "" for the Eq. 18 schedule,
    "; shooting: leg ends within X m, Y deg" for the shooting fit."""
    r = compiled.shooting
    if r is None:
        return ""
    return (f"; shooting: leg ends within {float(r.position_error_m.max()):.1e} m, "
            f"{float(r.attitude_error_deg.max()):.1e} deg")
