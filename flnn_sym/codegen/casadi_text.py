"""CasADi's generated C made into library source: warning-free, guarded, precision-generic.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import casadi as ca

from .rewrites import calls_scheduled_first

__all__ = ["REAL_TYPES", "warning_free", "generate_casadi", "kernel_sizes", "internal_kernels"]


_FUNCTION = re.compile(r"^((?:static |CASADI_SYMBOL_EXPORT )[^;{}]*?\b(\w+)\(([^()]*)\)\s*)"
                       r"\{\n(.*?)^\}", re.M | re.S)


_DECLARATION = re.compile(r"\s+(?:const\s+)?(?:casadi_real|casadi_int|int|double|float)\b"
                          r"[^=();]*;$")


def _void_unused(match: re.Match) -> str:
    """One function of CasADi's file, with ``(void)p;`` for each parameter it does not use."""
    head, _, params, body = match.groups()
    names = [re.findall(r"\w+", p)[-1] for p in params.split(",")
             if p.strip() and p.strip() != "void"]
    unused = [n for n in names if not re.search(rf"\b{n}\b", body)]
    lines = body.split("\n")
    k = 0
    while k < len(lines) and _DECLARATION.match(lines[k]):
        k += 1
    lines[k:k] = [f"  (void){n};" for n in unused]
    return head + "{\n" + "\n".join(lines) + "}"


def warning_free(text: str, header: str, header_name: str) -> str:
    """CasADi's generated C with the edits that make it compile without warnings.

    Parameters
    ----------
    text : str
        A file CasADi's ``CodeGenerator`` wrote.
    header : str
        The header it wrote with it (its prototypes).
    header_name : str
        That header's file name, which the file then includes.

    Returns
    -------
    str
        The same functions and statements, with ``(void)p;`` for each parameter a function
        does not use, ``(a?b:0)`` written ``(!(a>=0&&a<=0)?b:0)`` (the same value: true
        for a nonzero a and for a NaN, as C's conversion to bool; no implicit conversion
        and no ``==`` on floats), the helpers ``casadi_sq`` and ``casadi_fabs`` static,
        its header included and a prototype for each exported function the header lacks.

    Notes
    -----
    What ``gcc -Wall -Wextra`` (unused parameters) and ``clang -Weverything``
    (``-Wfloat-conversion``, ``-Wmissing-prototypes``) find in CasADi's output; the
    arithmetic is CasADi's, untouched.
    """
    text = _FUNCTION.sub(_void_unused, text)
    text = re.sub(r"\((a\d+)\?", r"(!(\1>=0&&\1<=0)?", text)
    text = re.sub(r"^casadi_real (casadi_sq|casadi_fabs)\(", r"static casadi_real \1(", text,
                  flags=re.M)
    for helper in ("casadi_sq", "casadi_fabs"):          # a static helper must be used
        if not re.search(rf"\b{helper}\(a", text):
            text = re.sub(rf"^static casadi_real {helper}\(.*?^\}}\n", "", text,
                          flags=re.M | re.S)
            text = re.sub(rf"^#define {helper} .*\n", "", text, flags=re.M)
    exported = re.findall(r"^CASADI_SYMBOL_EXPORT ([^{;]*?\b(\w+)\([^{;]*?\))\s*\{", text,
                          flags=re.M)
    missing = [f"CASADI_SYMBOL_EXPORT {sig};" for sig, name in exported
               if not re.search(rf"\b{name}\(", header)]
    marker = "/* Symbol visibility in DLLs */"
    at = text.index(marker)
    end = text.index("#endif\n\n", at) + len("#endif\n\n")
    return (text[:end] + f'#include "{header_name}"\n\n'
            + "/* Prototypes of the exported functions its header does not declare */\n"
            + "\n".join(missing) + "\n\n" + text[end:])


def _guarded(header: str, guard: str) -> str:
    """CasADi's header inside an include guard (it has none)."""
    return f"#ifndef {guard}\n#define {guard}\n\n{header.rstrip()}\n\n#endif /* {guard} */\n"


def generate_casadi(functions: list[ca.Function], *, name: str, internal_prefix: str,
                    directory: Path) -> tuple[str, str]:
    """Write ``functions`` with one CasADi ``CodeGenerator`` (``name`` and its header).

    Parameters
    ----------
    functions : list of casadi.Function
        In the order they are added.
    name : str
        The C file name, e.g. ``flnn_casadi.c``.
    internal_prefix : str
        Prefix of CasADi's internal symbols (``casadi_f0`` …), so that two libraries link.
    directory : Path
        Where the files go.

    Returns
    -------
    tuple of str
        The text of the ``.c`` and of the ``.h`` file.

    Notes
    -----
    ``{"with_header": True, "prefix": internal_prefix}``; CasADi writes the files, then the
    ``.c`` is rewritten by :func:`warning_free` and the header gets an include guard (the
    returned texts are CasADi's own).
    """
    gen = ca.CodeGenerator(name, {"with_header": True, "prefix": internal_prefix})
    for fn in functions:
        gen.add(fn)
    gen.generate(str(directory) + os.sep)
    stem = name[:-2]
    source = (directory / f"{stem}.c").read_text(encoding="utf-8")
    header = (directory / f"{stem}.h").read_text(encoding="utf-8")
    (directory / f"{stem}.c").write_text(warning_free(source, header, f"{stem}.h"),
                                         encoding="utf-8")
    (directory / f"{stem}.h").write_text(_guarded(header, f"{stem.upper()}_H"),
                                         encoding="utf-8")
    return source, header


def kernel_sizes(header: str, name: str) -> dict[str, int]:
    """The work sizes ``<name>_SZ_ARG`` … ``_SZ_W`` that CasADi's header defines.

    Parameters
    ----------
    header : str
        Text of a CasADi-generated header.
    name : str
        A function in it.

    Returns
    -------
    dict
        ``SZ_ARG``, ``SZ_RES``, ``SZ_IW``, ``SZ_W`` → int.

    Raises
    ------
    RuntimeError
        If one is missing (the C that uses the function would not compile).

    Notes
    -----
    The wrapper's stack frames use these macros; checking them here fails early.
    """
    out = {}
    for key in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"):
        match = re.search(rf"#define {re.escape(name)}_{key} (\d+)", header)
        if match is None:
            raise RuntimeError(f"generated header has no {name}_{key}")
        out[key] = int(match.group(1))
    return out


REAL_TYPES = ("double", "float")
"""The floating-point types the library can be written in (``flnn-sym codegen --real``)."""


_LIBM_CALL = re.compile(r"\b(sin|cos|tan|exp|log|sqrt|fabs|tanh|atan|atan2|pow|floor|ceil|"
                        r"fmin|fmax|sinh|cosh|asin|acos|erf)\(")


_REAL_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")


_WRAPPER = re.compile(r"^CASADI_SYMBOL_EXPORT int (\w+)\(const casadi_real\*\* arg, "
                      r"casadi_real\*\* res, casadi_int\* iw, casadi_real\* w, int mem\)\{\n"
                      r"  return (casadi_f\d+)\(arg, res, iw, w, mem\);\n\}", re.M)


_BODY = re.compile(r"^static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?)^\}\n", re.M | re.S)


def _kernel_body(name: str, body: str, n_in: int, n_out: int, real: str,
                 skip: int = 0) -> str:
    """One CasADi function body as a static function over restrict pointers (without its
    first ``skip`` outputs: their stores are dropped)."""
    lines = body.rstrip("\n").split("\n")
    if not lines or lines[-1].strip() != "return 0;":
        raise RuntimeError(f"{name}: CasADi's body does not end with 'return 0;'")
    text = "\n".join(line for line in lines[:-1]
                     if not any(line.strip().startswith(f"if (res[{j}]!=0) res[{j}][")
                                for j in range(skip)))
    if skip:
        text = re.sub(r"res\[(\d+)\]", lambda m: f"res[{int(m.group(1)) - skip}]", text)
        n_out -= skip
    text = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"in\1[\2]", text)
    text = re.sub(r"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=", r"out\1[\2]=", text)
    text = re.sub(r"\((a\d+)\?", r"(!(\1>=0&&\1<=0)?", text)          # no float-to-bool conversion
    text = text.replace("casadi_real", real).replace("casadi_fabs(", "fabs(")
    if real == "float":
        text = _LIBM_CALL.sub(lambda m: f"{m.group(1)}f(", text)
        text = _REAL_LITERAL.sub(lambda m: f"{m.group(1)}f", text)
    leftover = re.search(r"\b(arg|res|iw|w|mem)\b|\bcasadi_(?!sq\()\w*", text)
    if leftover is not None:
        raise RuntimeError(f"{name}: CasADi's code uses {leftover.group(0)!r}, which the "
                           "internal kernels do not support")
    params = [f"const {real} *restrict in{i}" for i in range(n_in)]
    params += [f"{real} *restrict out{i}" for i in range(n_out)]
    unused = [f"    (void)in{i};" for i in range(n_in) if f"in{i}[" not in text]
    unused += [f"    (void)out{i};" for i in range(n_out) if f"out{i}[" not in text]
    lines = text.split("\n")
    k = 0                                  # the (void) casts after the declarations
    while k < len(lines) and re.match(rf"\s+{real} a\w+", lines[k]):
        k += 1
    head = f"static void {name}(" + ",\n        ".join(params) + ")\n{\n"
    return head + "\n".join(lines[:k] + unused + lines[k:]) + "\n}\n"


def internal_kernels(functions: list[ca.Function], *, real: str = "double") -> str:
    """CasADi's code of ``functions`` as static C functions for the library's one compile unit.

    Parameters
    ----------
    functions : list of casadi.Function
        The kernels the API calls.
    real : str
        ``double`` or ``float`` (:data:`REAL_TYPES`): the type of every number; with
        ``float`` the literals get an ``f`` suffix and libm's calls their float versions.

    Returns
    -------
    str
        A helper ``casadi_sq`` and ``static void <name>(const real *restrict in0, …,
        real *restrict out0, …)`` per function, in order.

    Raises
    ------
    RuntimeError
        If CasADi's code has a shape this rewriting does not know (work arrays, other
        helpers): generation stops rather than write different arithmetic.

    Notes
    -----
    One CasADi ``CodeGenerator`` (in a temporary directory) writes the functions, each with
    its libm calls scheduled first (:func:`calls_scheduled_first`; the extra output's
    stores are dropped). The statements are CasADi's, in CasADi's order; only the access to
    the arguments changes (``arg[i]? arg[i][j] : 0`` becomes ``in<i>[j]``,
    ``if (res[i]!=0) res[i][j]=`` becomes ``out<i>[j]=``) and ``(a?b:0)`` tests
    ``!(a>=0&&a<=0)`` (the same value, no implicit float-to-bool conversion). Static, so no
    kernel is visible outside the library's object and two libraries never collide;
    restrict and the fixed arguments let the compiler inline them into the API.
    """
    if real not in REAL_TYPES:
        raise ValueError(f"real must be one of {', '.join(REAL_TYPES)} (got {real!r})")
    scheduled = [calls_scheduled_first(fn) for fn in functions]
    gen = ca.CodeGenerator("kernels.c", {"prefix": "internal_"})
    for fn in scheduled:
        gen.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + os.sep)
        c_text = (Path(tmp) / "kernels.c").read_text(encoding="utf-8")
    wrappers = dict(_WRAPPER.findall(c_text))
    bodies = dict(_BODY.findall(c_text))
    parts = [f"static {real} casadi_sq({real} x)\n{{\n    return x * x;\n}}\n"]
    for fn in scheduled:
        inner = wrappers.get(fn.name())
        if inner is None or inner not in bodies:
            raise RuntimeError(f"{fn.name()} is not in CasADi's generated code")
        parts.append(f"/* {fn.name()}: CasADi's {inner}, libm calls first */\n"
                     + _kernel_body(fn.name(), bodies[inner], fn.n_in(), fn.n_out(), real,
                                    skip=1))
    return "\n".join(parts)
