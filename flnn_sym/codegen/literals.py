"""Numbers and text as C: exact double literals, ``static const`` arrays, safe comments.

Each helper returns at most the text of one C declaration; the surrounding C lives in the
templates (:mod:`flnn_sym.codegen.render`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["c_double", "c_real", "c_array", "c_string_lines", "comment_safe", "number_text",
           "matrix_text"]


def c_double(value: float) -> str:
    """A C double literal that reads back to exactly ``value``.

    Parameters
    ----------
    value : float
        A finite number.

    Returns
    -------
    str
        ``repr(value)``, with ``.0`` appended to an integer.

    Raises
    ------
    ValueError
        For a NaN or an infinity.

    Notes
    -----
    ``repr`` of a float is the shortest string that rounds back to it (Python 3.1+), and C's
    ``strtod`` rounds correctly, so the constant in C is bit-identical.
    """
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"cannot bake a non-finite constant into C: {value}")
    text = repr(value)
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def number_text(value: float) -> str:
    """``repr(float(value))``: a number in a comment, exactly.

    Parameters
    ----------
    value : float
        The number.

    Returns
    -------
    str
        Its shortest exact decimal form.

    Notes
    -----
    For comments only; :func:`c_double` writes literals.
    """
    return repr(float(value))


def matrix_text(mat: np.ndarray) -> str:
    """A vector or matrix for a comment: ``a * I9``, ``diag(...)`` or ``[a, b; c, d]``.

    Parameters
    ----------
    mat : ndarray
        (n,) or (n, m).

    Returns
    -------
    str
        The shortest of the three forms that is exact.

    Notes
    -----
    Used for the design constants listed in ``<prefix>.h``.
    """
    mat = np.asarray(mat, dtype=float)
    if mat.ndim == 1:
        return "[" + ", ".join(number_text(v) for v in mat) + "]"
    if np.array_equal(mat, np.diag(np.diag(mat))):
        diag = np.diag(mat)
        if np.all(diag == diag[0]):
            return f"{number_text(diag[0])} * I{mat.shape[0]}"
        return "diag(" + ", ".join(number_text(v) for v in diag) + ")"
    return "[" + "; ".join(", ".join(number_text(v) for v in row) for row in mat) + "]"


def comment_safe(text: str) -> str:
    """``text`` made safe inside a C comment: printable ASCII, no ``*/``.

    Parameters
    ----------
    text : str
        Any text (a scenario's description, an expression).

    Returns
    -------
    str
        Non-ASCII and control characters replaced by ``?``, ``*/`` by ``* /``.

    Notes
    -----
    Generated files are ASCII.
    """
    text = "".join(c if 32 <= ord(c) < 127 else "?" for c in text)
    return text.replace("*/", "* /")


def c_real(value: float, real: str = "double") -> str:
    """A literal of C type ``real`` that reads back to ``value`` rounded to ``real``.

    Parameters
    ----------
    value : float
        A finite number.
    real : str
        ``double`` or ``float``.

    Returns
    -------
    str
        :func:`c_double`; for ``float``, that of ``value`` rounded to single precision,
        with an ``f`` suffix.

    Notes
    -----
    The float's decimal form is exact, so the literal is the float nearest ``value``
    (no double rounding).
    """
    if real == "float":
        return c_double(float(np.float32(value))) + "f"
    return c_double(value)


def c_array(name: str, values: np.ndarray, *, groups: list[tuple[str, int]] | None = None,
            indent: str = "    ", real: str = "double") -> str:
    """A ``static const <real> name[n] = {...};`` definition, six values a line.

    Parameters
    ----------
    name : str
        The array's C name.
    values : ndarray
        Its values (flattened, C order).
    groups : list of (str, int) or None
        Consecutive runs of values, each under a ``/* label */`` line.
    indent : str
        Indentation of the value lines.
    real : str
        The element type, ``double`` or ``float`` (any other text is used as the type
        name, with double literals).

    Returns
    -------
    str
        The definition.

    Notes
    -----
    Values are :func:`c_real` literals (exact).
    """
    values = np.asarray(values, dtype=float).ravel()
    if groups is None:
        groups = [("", values.size)]
    body, start = [], 0
    for label, count in groups:
        chunk = [c_real(v, "float" if real == "float" else "double")
                 for v in values[start:start + count]]
        rows = [", ".join(chunk[i:i + 6]) for i in range(0, len(chunk), 6)]
        if label:
            body.append(f"{indent}/* {label} */")
        body.extend(f"{indent}{row}," for row in rows)
        start += count
    return f"static const {real} {name}[{values.size}] = {{\n" + "\n".join(body) + "\n};"


def c_string_lines(text: str, width: int = 80) -> str:
    """``text`` as adjacent C string literals of at most ``width`` characters.

    Parameters
    ----------
    text : str
        Text without ``"``, ``\\`` or newlines.
    width : int
        Characters per literal.

    Returns
    -------
    str
        One indented literal a line.

    Raises
    ------
    ValueError
        If the text would need escapes.

    Notes
    -----
    C concatenates adjacent literals, so the lines form one string.
    """
    if any(c in text for c in '"\\\n'):
        raise ValueError("text needs no escapes here")
    return "\n".join(f'    "{text[i:i + width]}"' for i in range(0, len(text), width))
