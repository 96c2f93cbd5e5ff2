"""One module per numbered check of :mod:`flnn_sym.verify`, each exporting one
:class:`NumberedCheck`.

1. :mod:`.fd` — ``vdot_fd``; 2. :mod:`.chain_links` — ``chain.*``; 3. :mod:`.comparison` —
``comparison_20``; 4. :mod:`.ultimate` — ``ultimate_bound``; 5. :mod:`.assumptions` —
``assumption.*``; 6. :mod:`.closure` — ``closure``. :data:`flnn_sym.verify.registry.REGISTRY`
lists them in order; adding a check is one module here and one line there.
"""

from .base import NumberedCheck, Outcome

__all__ = ["NumberedCheck", "Outcome"]
