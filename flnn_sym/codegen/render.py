"""The one template mechanism: files under ``templates/``, filled with ``string.Template``.

The C, the ``Makefile``, ``CMakeLists.txt`` and the library's ``README.md`` are real files
in the package (``flnn_sym/codegen/templates/``, read with :mod:`importlib.resources`);
``${name}`` marks a value and ``$$`` a literal ``$`` (``$$(CC)`` in the Makefile). Filling is
strict both ways: a placeholder without a value, a value without a placeholder and a
malformed ``$`` all raise :class:`TemplateError` naming the template, so a damaged
template fails generation instead of producing a subtly different library. ``api.c`` is
plain C and is read as it is (:func:`template_text`).
"""

from __future__ import annotations

from importlib import resources
from string import Template

__all__ = ["TEMPLATE_PACKAGE", "TemplateError", "template_text", "fill", "render"]

TEMPLATE_PACKAGE = "flnn_sym.codegen"
"""The package whose ``templates/`` directory holds the templates."""


class TemplateError(RuntimeError):
    """A template is missing or does not fit its values; the message names it.

    Parameters
    ----------
    template : str
        The template's file name (or a label for inline text).
    problem : str
        What is wrong.

    Notes
    -----
    A packaging fault or an edited template, never bad user input: the command line
    reports it as an internal error.
    """

    def __init__(self, template: str, problem: str) -> None:
        self.template = template
        self.problem = problem
        super().__init__(f"template {template}: {problem}")


def template_text(name: str) -> str:
    """The text of template ``name``, from the package's ``templates/`` directory.

    Parameters
    ----------
    name : str
        File name, e.g. ``api.c``.

    Returns
    -------
    str
        Its contents.

    Raises
    ------
    TemplateError
        If the package has no such template (an incomplete installation).

    Notes
    -----
    ``importlib.resources``, so it works from a wheel or a zip as well as a checkout.
    """
    path = resources.files(TEMPLATE_PACKAGE).joinpath("templates", name)
    try:
        return path.read_text(encoding="utf-8")
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        raise TemplateError(name, "is missing from the package (flnn_sym/codegen/templates/; "
                                  "reinstall flnn_sym)") from None


def _identifiers(template: Template, label: str) -> set[str]:
    """The placeholder names of ``template``; a malformed ``$`` is an error."""
    names = set()
    for match in template.pattern.finditer(template.template):
        if match.group("invalid") is not None:
            text = template.template
            line = text.count("\n", 0, match.start("invalid")) + 1
            raise TemplateError(label, f"line {line}: a '$' that is neither ${{name}} nor $$ "
                                       f"(write $$ for a literal $)")
        name = match.group("named") or match.group("braced")
        if name is not None:
            names.add(name)
    return names


def fill(text: str, label: str, **values: str) -> str:
    """Fill the ``${name}`` placeholders of ``text``, strictly.

    Parameters
    ----------
    text : str
        Template text.
    label : str
        Its name, for messages.
    **values : str
        One value per placeholder.

    Returns
    -------
    str
        The filled text.

    Raises
    ------
    TemplateError
        A placeholder without a value, a value without a placeholder, or a malformed ``$``.

    Notes
    -----
    ``string.Template.substitute`` after the two-way check; values are inserted as they are
    (a ``$`` in a value stays).
    """
    template = Template(text)
    names = _identifiers(template, label)
    missing, unused = sorted(names - set(values)), sorted(set(values) - names)
    if missing:
        raise TemplateError(label, f"no value for ${{{missing[0]}}}"
                                   + (f" (and {len(missing) - 1} more)" if missing[1:] else ""))
    if unused:
        raise TemplateError(label, f"has no ${{{unused[0]}}} placeholder for its value")
    return template.substitute(values)


def render(name: str, **values: str) -> str:
    """Fill template ``name`` with ``values``.

    Parameters
    ----------
    name : str
        Template file name under ``templates/``.
    **values : str
        One value per placeholder.

    Returns
    -------
    str
        The generated file's text.

    Raises
    ------
    TemplateError
        See :func:`template_text` and :func:`fill`.

    Notes
    -----
    The one way generated files are made from templates.
    """
    return fill(template_text(name), name, **values)
