"""What may become a C name: the prefix, the controllers and the scenario's name.

Every generated symbol and file starts with a prefix (STYLE 5: ``flnn_<stage>_<quantity>``);
:func:`validate_c_identifier` says which prefixes C, C++ and CasADi leave free.
"""

from __future__ import annotations

import math
import re

from ..scenario import Scenario, ScenarioError

__all__ = [
    "CODEGEN_CONTROLLERS",
    "DEFAULT_PREFIX",
    "C_KEYWORDS",
    "CONTROLLER_IDS",
    "CodegenError",
    "STANDARD_HEADERS",
    "validate_c_identifier",
    "validate_tau_max",
    "resolve_controllers",
    "check_scenario_name",
]

CODEGEN_CONTROLLERS = ("thm1", "thm2")
"""Controllers the library can contain: Theorem 1 and Theorem 2."""

DEFAULT_PREFIX = "flnn"
"""Default prefix of every generated C symbol (STYLE 5: ``flnn_<stage>_<quantity>``)."""

C_KEYWORDS = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef
    union unsigned void volatile while _Bool _Complex _Imaginary _Alignas _Alignof _Atomic
    _Generic _Noreturn _Static_assert _Thread_local alignas alignof bool constexpr false
    nullptr static_assert thread_local true typeof typeof_unqual _BitInt _Decimal32 _Decimal64
    _Decimal128
""".split())
"""Keywords of C99, C11, C17 and C23."""

STANDARD_HEADERS = frozenset("""
    assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal
    stdalign stdarg stdatomic stdbit stdbool stdckdint stddef stdint stdio stdlib stdnoreturn
    string tgmath threads time uchar wchar wctype
""".split())
"""The standard headers of C99 to C23, without ``.h``: a prefix must not name one, or the
library's ``<prefix>.h`` would shadow it for every file compiled beside it."""

_RESERVED_FUTURE = re.compile(r"(str|mem|wcs|is|to)[a-z]|E[A-Z0-9]|(atomic|memory|cnd|mtx|thrd|"
                              r"tss|cr|FE|LC|SIG|PRI|SCN|INT|UINT|ATOMIC|TIME)_|SIG[A-Z]")
"""C's reserved future-library names (C17 7.31) as a prefix of ``p`` or of ``P``."""

CONTROLLER_IDS = {"thm1": 1, "thm2": 2}
"""Value of each controller's ``<PREFIX>_<CONTROLLER>`` constant in the C API."""

_MAX_PREFIX = 32
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_SCENARIO_NAME = re.compile(r"[A-Za-z0-9_-]+\Z")


class CodegenError(ValueError):
    """A name or an option cannot become C. ``str(err)`` is one line naming it and the rule.

    Parameters
    ----------
    field : str
        What was given, e.g. ``prefix``.
    rule : str
        The rule it breaks.

    Notes
    -----
    The command line turns it into ``UsageError`` (exit code 2) naming the option.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"{field} {rule}")


def validate_c_identifier(name: object, *, field: str = "prefix") -> str:
    """Check that ``name`` may start every generated C symbol.

    Parameters
    ----------
    name : object
        The candidate, e.g. the ``--prefix`` or a controller name.
    field : str
        What it is, for the message.

    Returns
    -------
    str
        ``name``, unchanged.

    Raises
    ------
    CodegenError
        When it is not a valid, unreserved C identifier.

    Notes
    -----
    Rules: ASCII letters, digits and ``_``, not starting with a digit; not a keyword of C99
    to C23 (:data:`C_KEYWORDS`); not starting or ending with ``_`` and without ``__``
    (a leading underscore is reserved to the implementation, ``__`` to C++, and a trailing
    one would make ``__`` in the generated names); not starting with ``casadi`` (the
    namespace of CasADi's own generated symbols); at most 32 characters; not the name of
    a standard header (:data:`STANDARD_HEADERS`: ``math.h`` beside the sources would shadow
    ``<math.h>``) and not starting a name C reserves for future library use (C17 7.31:
    ``str``, ``mem``, ``wcs``, ``is``, ``to`` and a lower-case letter; ``E`` and a digit or
    upper-case letter, which also rules out every prefix whose upper-case form, the macros'
    prefix, starts so; ``atomic_``, ``memory_``, ``cnd_``, ``mtx_``, ``thrd_``, ``tss_``,
    ``cr_``, ``FE_``, ``LC_``, ``SIG``, ``PRI``, ``SCN``, ``INT``/``UINT`` … ``_``).
    """
    if not isinstance(name, str) or not name:
        raise CodegenError(field, f"must be a non-empty C identifier (got {name!r})")
    if not _IDENTIFIER.match(name):
        raise CodegenError(field, f"must be a C identifier: ASCII letters, digits and '_', "
                                  f"not starting with a digit (got {name!r})")
    if name in C_KEYWORDS:
        raise CodegenError(field, f"must not be a C keyword (got {name!r})")
    if name.startswith("_") or name.endswith("_") or "__" in name:
        raise CodegenError(field, f"must not start or end with '_' or contain '__', which "
                                  f"are reserved in C and C++ (got {name!r})")
    if name.lower().startswith("casadi"):
        raise CodegenError(field, f"must not start with 'casadi', the namespace of CasADi's "
                                  f"generated symbols (got {name!r})")
    if name.lower() in STANDARD_HEADERS:
        raise CodegenError(field, f"must not name a standard C header: {name}.h would shadow "
                                  f"<{name.lower()}.h> (got {name!r})")
    for candidate in (name, name.upper()):
        if _RESERVED_FUTURE.match(candidate + "_"):
            raise CodegenError(field, f"must not start like a name C reserves for future "
                                      f"library use (str…, mem…, is…, to…, E[A-Z0-9]…; C17 "
                                      f"7.31) (got {name!r})")
    if len(name) > _MAX_PREFIX:
        raise CodegenError(field, f"must have at most {_MAX_PREFIX} characters "
                                  f"(got {len(name)})")
    return name


def validate_tau_max(tau_max: object) -> tuple[float, float] | None:
    """Check optional torque limits: two finite numbers > 0, or None.

    Parameters
    ----------
    tau_max : object
        None, or a pair (T1, T2) of joint torque limits. [N m]

    Returns
    -------
    tuple of float or None
        ``(T1, T2)`` as floats, or None.

    Raises
    ------
    CodegenError
        ``tau_max`` field: not a pair of finite positive numbers.

    Notes
    -----
    A limit of 0 or below would clamp every torque; a non-finite one limits nothing.
    """
    if tau_max is None:
        return None
    try:
        values = tuple(float(v) for v in tau_max)        # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise CodegenError("tau_max", f"must be two numbers T1,T2 (got {tau_max!r})") from None
    if len(values) != 2 or not all(math.isfinite(v) and v > 0 for v in values):
        raise CodegenError("tau_max", f"must be two finite numbers > 0, T1,T2 in N m "
                                      f"(got {tau_max!r})")
    return values


def resolve_controllers(controllers: tuple[str, ...] | list[str] | str) -> tuple[str, ...]:
    """The controllers asked for, checked, without repeats, in :data:`CODEGEN_CONTROLLERS` order.

    Parameters
    ----------
    controllers : tuple of str or list of str or str
        ``thm1``, ``thm2``, several of them, or ``"all"``.

    Returns
    -------
    tuple of str
        A non-empty subset of :data:`CODEGEN_CONTROLLERS`.

    Raises
    ------
    CodegenError
        For an unknown or empty choice.

    Notes
    -----
    The order is the library's, whatever the order asked: the first is the example's and
    the test driver's default.
    """
    if isinstance(controllers, str):
        controllers = CODEGEN_CONTROLLERS if controllers == "all" else (controllers,)
    out = tuple(dict.fromkeys(controllers))
    if not out or any(c not in CODEGEN_CONTROLLERS for c in out):
        raise CodegenError("controller", f"must be one of {', '.join(CODEGEN_CONTROLLERS)} "
                                         f"or all (got {controllers!r})")
    for c in out:
        validate_c_identifier(c, field="controller")
    return tuple(c for c in CODEGEN_CONTROLLERS if c in out)


def check_scenario_name(scenario: Scenario) -> None:
    """Check that the scenario's name may appear in generated C comments and strings.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    None
        When the name is a word of letters, digits, ``-`` and ``_``.

    Raises
    ------
    ScenarioError
        Otherwise (``name`` field).

    Notes
    -----
    Such a name needs no escaping in a C string and cannot close a comment.
    """
    if not _SCENARIO_NAME.match(scenario.name):
        raise ScenarioError("name", f"must be a word of letters, digits, - and _ to appear in "
                                    f"generated C (got {scenario.name!r})")
