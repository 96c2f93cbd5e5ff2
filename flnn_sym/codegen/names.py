"""What may become a C name: the prefix, the controllers and the scenario's name.

Every generated symbol and file starts with a prefix (STYLE 5: ``flnn_<stage>_<quantity>``);
:func:`validate_c_identifier` says which prefixes C, C++ and CasADi leave free.
"""

from __future__ import annotations

import re

from ..scenario import Scenario, ScenarioError

__all__ = [
    "CODEGEN_CONTROLLERS",
    "DEFAULT_PREFIX",
    "C_KEYWORDS",
    "CONTROLLER_IDS",
    "CodegenError",
    "validate_c_identifier",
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
    namespace of CasADi's own generated symbols); at most 32 characters.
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
    if len(name) > _MAX_PREFIX:
        raise CodegenError(field, f"must have at most {_MAX_PREFIX} characters "
                                  f"(got {len(name)})")
    return name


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
