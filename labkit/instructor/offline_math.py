"""Feedback that reads offline: formulas written as MathML when the feedback is made.

nbgrader's feedback template loads MathJax from a CDN, so a student who opens the feedback
without a network sees raw LaTeX.  :class:`OfflineMath`, a feedback preprocessor, turns the
formulas of markdown cells (``$…$``, ``$$…$$``, ``\\(…\\)``, ``\\[…\\]``; code spans and fenced code
left alone) and LaTeX outputs (``text/latex``, as sympy displays) into MathML with
`latex2mathml <https://pypi.org/project/latex2mathml/>`_, which browsers render natively
(Chromium since 109, Firefox, Safari): the HTML file stays one self-contained file, with nothing
to copy beside it.  :func:`drop_mathjax` then removes the template's MathJax script from the
written page, so opening it makes no request to the network at all.

A formula latex2mathml cannot convert is shown as its LaTeX source in a ``code`` element (never
as a bare ``$…$``) and noted in the log.
"""

from __future__ import annotations

import html
import logging
import re
from pathlib import Path

from nbconvert.preprocessors import Preprocessor
from traitlets import Bool

__all__ = ["OfflineMath", "to_mathml", "convert_markdown", "drop_mathjax", "MATH_CLASS"]

#: CSS class of every converted formula's wrapper
MATH_CLASS = "labkit-math"

_log = logging.getLogger("traitlets")

# code first (kept as is), then the math delimiters as Jupyter reads them (``$0 = $`` is a formula
# too); a $ preceded by a backslash is a dollar sign
_PIECES = re.compile(
    r"(?P<fence>^(?P<tick>```+|~~~+)[^\n]*\n.*?(?:^(?P=tick)[ \t]*$|\Z))"
    r"|(?P<code>(?P<bt>`+).+?(?P=bt))"
    r"|\$\$(?P<dd>.+?)\$\$"
    r"|\\\[(?P<bb>.+?)\\\]"
    r"|\\\((?P<pp>.+?)\\\)"
    r"|(?<![\\$])\$(?P<d>(?:[^$\n\\]|\\.)+?)\$",
    re.S | re.M)

# characters markdown would act on inside the inline HTML, written as character references
_MD_SPECIAL = {"*": "&#42;", "_": "&#95;", "`": "&#96;", "\\": "&#92;", "$": "&#36;", "~": "&#126;",
               "[": "&#91;", "]": "&#93;"}


def to_mathml(tex: str, display: bool = False, block: bool | None = None) -> str:
    """``tex`` as one MathML element (``display``: a display formula) wrapped in a div (``block``,
    default ``display``: for a formula that is its own paragraph) or a span.

    Raises nothing: a formula that cannot be converted comes back as its source in ``<code>``.
    """
    import latex2mathml.converter

    tag = "div" if (display if block is None else block) else "span"
    try:
        mathml = latex2mathml.converter.convert(tex.strip(), display="block" if display else "inline")
    except Exception as exc:  # noqa: BLE001 - latex2mathml raises many kinds for what it lacks
        _log.warning("feedback: a formula was kept as LaTeX source (latex2mathml: %s: %s): %s",
                     type(exc).__name__, exc, tex[:200])
        source = "".join(_MD_SPECIAL.get(ch, ch) for ch in html.escape(tex.strip(), quote=False))
        return f"<{tag} class='{MATH_CLASS} {MATH_CLASS}-source'><code>{source}</code></{tag}>"
    # markdown must not read the MathML's text as emphasis, code or a link, nor a later renderer
    # its dollars as math: the special characters outside tags become character references
    parts = re.split(r"(<[^>]*>)", mathml)
    mathml = "".join(p if p.startswith("<") else "".join(_MD_SPECIAL.get(ch, ch) for ch in p)
                     for p in parts)
    return f"<{tag} class='{MATH_CLASS}'>{mathml}</{tag}>"


def convert_markdown(source: str) -> str:
    """A markdown cell's source with every formula as MathML (code spans and fences kept)."""
    def one(m: re.Match) -> str:
        if m.group("fence") or m.group("code"):
            return m.group(0)
        for key, display in (("dd", True), ("bb", True), ("pp", False), ("d", False)):
            if m.group(key) is not None:
                # a display formula alone on its lines is its own HTML block, else a span
                alone = display and _alone(m)
                converted = to_mathml(m.group(key), display, alone)
                return f"\n\n{converted}\n\n" if alone else converted
        return m.group(0)

    return _PIECES.sub(one, source)


def _alone(m: re.Match) -> bool:
    before = m.string[:m.start()].rsplit("\n", 1)[-1]
    after = m.string[m.end():].split("\n", 1)[0]
    return not before.strip() and not after.strip()


def _latex_output(text: str) -> str | None:
    """HTML for a ``text/latex`` output (``$…$``, ``$$…$$``, or bare LaTeX), or None."""
    text = text.strip()
    if not text:
        return None
    m = re.fullmatch(r"\$\$(.+)\$\$|\$(.+)\$|\\\[(.+)\\\]", text, re.S)
    tex = next((g for g in m.groups() if g is not None), text) if m else text
    return to_mathml(tex, display=True)


class OfflineMath(Preprocessor):
    """Feedback preprocessor: formulas in markdown cells and LaTeX outputs as MathML."""

    enabled = Bool(True).tag(config=True)  # nbconvert runs a preprocessor only when enabled

    def preprocess_cell(self, cell, resources, index):
        if cell.cell_type == "markdown" and ("$" in cell.source or "\\(" in cell.source
                                             or "\\[" in cell.source):
            cell.source = convert_markdown(cell.source)
        elif cell.cell_type == "code":
            for out in cell.get("outputs", []):
                data = out.get("data") if isinstance(out, dict) else None
                if not isinstance(data, dict):
                    continue
                if "text/latex" in data and "text/html" not in data:
                    converted = _latex_output(_text(data["text/latex"]))
                    if converted is not None:
                        data["text/html"] = converted
                        del data["text/latex"]
                elif "text/markdown" in data and "text/html" not in data:
                    data["text/markdown"] = convert_markdown(_text(data["text/markdown"]))
        return cell, resources


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


# the script block nbconvert's mathjax macro writes (base/mathjax.html.j2)
_MATHJAX = re.compile(r"<!-- Load mathjax -->.*?<!-- End of mathjax configuration -->", re.S)


def drop_mathjax(folder: Path) -> list[Path]:
    """Remove the MathJax loader from every feedback page under ``folder``; the pages changed."""
    changed = []
    for page in sorted(Path(folder).rglob("*.html")):
        text = page.read_text(encoding="utf-8")
        new = _MATHJAX.sub("<!-- formulas are MathML (labkit): no MathJax, nothing from the "
                           "network -->", text)
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed
