"""The contract's import path for the scenario models (``from raildyn_core.scenario import Scenario``).

The models live in ``raildyn_core.schema.scenario`` (docs/architecture.md); this module re-exports its
public names so that users' scripts written against the documented path keep working."""

from raildyn_core.schema.scenario import *  # noqa: F403
from raildyn_core.schema.scenario import __all__  # noqa: F401
