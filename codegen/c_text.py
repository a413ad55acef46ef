"""Text from files (a vehicle's name, a file name) as C: only ever a fully escaped string literal.

Issue 14: a vehicle name placed in a C comment could close the comment (``*/``, or ``*\\`` +
newline + ``/`` after line splicing, or the trigraph ``??/``) and inject code.  Generated C
therefore never holds file-supplied text outside a string literal made here, in which every byte
outside a small safe set is a three-digit octal escape.  The loader also restricts names to a safe
character set (:data:`auvdepth.model.parameters.NAME_PATTERN`); this is the second, independent
guard, and the one that covers file names.
"""

from __future__ import annotations

import math
import string

#: Characters copied as they are: letters, digits, space and punctuation that means nothing
#: special in a C string literal, a comment or a trigraph (no quote, backslash, '?' or '*').
SAFE = frozenset(string.ascii_letters + string.digits + " _.,:;()+-/=<>[]{}!%&^|~")


def c_string_literal(text: str) -> str:
    """Return ``text`` (encoded as UTF-8) as a C string literal with everything unsafe octal-escaped.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
        ``"..."``: each byte outside :data:`SAFE` (every control, non-ASCII, quote, backslash,
        ``?`` and ``*`` byte) is written ``\\ooo`` (always three digits, so a following digit
        cannot extend it).  Valid C89 and later, with or without trigraphs.
    """
    out = []
    for byte in text.encode("utf-8", errors="surrogateescape"):
        ch = chr(byte)
        out.append(ch if ch in SAFE else f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def comment_safe(text: str) -> str:
    """``text`` for a ``#`` comment line of a data file: the same escaping, without the quotes (one line)."""
    return c_string_literal(text)[1:-1]


def c_double(v: float) -> str:
    """A C double literal of the number ``v`` that round-trips exactly (Python's shortest repr).

    Numbers from files (a vehicle's parameters, an envelope's bounds) reach generated C only so: as the
    literal of a finite float, never as the file's text.

    Raises
    ------
    ValueError
        For NaN or an infinity (no C99 literal).
    """
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"non-finite constant {v!r}")
    text = repr(v)
    return text if any(c in text for c in ".e") else text + ".0"
