"""Linear-model analysis: modes, critical speed, frequency response, applicability domain.

The package's names load on first use (PEP 562): importing one submodule (the API imports the request and
result models of ``results``, ``domain_schema``, ``ensemble``) must not import every analysis, whose
dependencies (scipy.optimize, the compiled simulation) were a second of the API's start-up. Five functions
share their module's name (``critical_speed`` in ``critical_speed.py``, ...): the import system sets a
loaded submodule as the package's attribute of that name, and ``_Package.__setattr__`` keeps the function
there instead, which is what the eager ``from .modes import modes`` of before left.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from raildyn_core.analysis.critical_speed import critical_speed, nonlinear_critical_speed
    from raildyn_core.analysis.domain import domain
    from raildyn_core.analysis.domain_schema import DomainRequest
    from raildyn_core.analysis.frequency_response import frequency_response
    from raildyn_core.analysis.modes import modes
    from raildyn_core.analysis.root_locus import root_locus

#: exported name -> the submodule defining it
_HOME = {"critical_speed": "critical_speed", "nonlinear_critical_speed": "critical_speed", "domain": "domain",
         "DomainRequest": "domain_schema", "frequency_response": "frequency_response", "modes": "modes",
         "root_locus": "root_locus"}

__all__ = ["modes", "critical_speed", "root_locus", "nonlinear_critical_speed", "frequency_response", "domain",
           "DomainRequest"]


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _HOME.get(name) == name:
            value = getattr(value, name)  # the submodule's function of the same name
        super().__setattr__(name, value)


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = importlib.import_module(f"{__name__}.{home}")
    value = getattr(module, name)
    globals()[name] = value
    return value


sys.modules[__name__].__class__ = _Package
