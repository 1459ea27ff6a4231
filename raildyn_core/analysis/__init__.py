"""Linear-model analysis: modes, critical speed, frequency response, applicability domain."""

from raildyn_core.analysis.critical_speed import critical_speed, nonlinear_critical_speed
from raildyn_core.analysis.domain import DomainRequest, domain
from raildyn_core.analysis.frequency_response import frequency_response
from raildyn_core.analysis.modes import modes
from raildyn_core.analysis.root_locus import root_locus

__all__ = ["modes", "critical_speed", "root_locus", "nonlinear_critical_speed", "frequency_response", "domain",
           "DomainRequest"]
