"""Linear-model analysis: modes, critical speed, frequency response, applicability domain."""

from .critical_speed import critical_speed, nonlinear_critical_speed
from .domain import DomainRequest, domain
from .frequency_response import frequency_response
from .modes import modes
from .root_locus import root_locus

__all__ = ["modes", "critical_speed", "root_locus", "nonlinear_critical_speed", "frequency_response", "domain",
           "DomainRequest"]
