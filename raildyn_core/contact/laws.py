"""Contact laws behind one protocol (issue #22 item 2): Kalker's linear law and Polach's.

What the rest of the core asks of a creep law, and nothing more:

- ``forces``: the compiled (T_x, T_y) of one contact at a given ellipse, ``(N, a, b, nu_x, nu_y, nu_s, mu,
  G, C11, C22, C23)`` (``safety`` rebuilds a run's wheel forces with it);
- ``spin_factor(a / b)``: the factor of the spin term that ``models.params.pack`` computes once per run;
- ``linear_constants(P)``: chi_x, chi_y, chi_s of (41) at the static load, the small-creepage slopes
  (the linear model's coefficients, and the limit every law must reach at small creepage).

The compiled functions are chosen here, outside the kernels: a kernel calls a module-level name bound to
one of them (a compile-time constant for numba), never a Python object. The normal-load iteration
(``contact.normal_load``, ``contact.table_load``) compiles Polach's law in its loop form
(``polach.creep_forces_scaled``: what the load does not change is kept out of the loop), the law
``NONLINEAR`` names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from numba import njit

from raildyn_core.contact import polach


@runtime_checkable
class ContactLaw(Protocol):
    @property
    def name(self) -> str: ...

    @property
    def forces(self) -> Any: ...

    def spin_factor(self, a_over_b: float) -> float: ...

    def linear_constants(self, P: Any) -> tuple[float, float, float]: ...


def _chi(P: Any) -> tuple[float, float, float]:
    ab = P.a0 * P.b0
    Q = P.Q_w
    return P.G * ab * P.C11 / Q, P.G * ab * P.C22 / Q, P.G * ab ** 1.5 * P.C23 / (P.r_w * Q)


@njit(cache=True, nogil=True)
def kalker_forces(N, a, b, nu_x, nu_y, nu_s, mu, G, C11, C22, C23):
    """Kalker's linear law, eq. (39): T_x = -G ab C11 nu_x, T_y = -G ab C22 nu_y - G (ab)^1.5 C23 nu_s."""
    ab = a * b
    return -G * ab * C11 * nu_x, -G * ab * C22 * nu_y - G * ab * math.sqrt(ab) * C23 * nu_s


@dataclass(frozen=True)
class _Polach:
    name: str = "polach"
    forces: Any = polach.creep_forces

    def spin_factor(self, a_over_b: float) -> float:
        """1 + 6.3 (1 - exp(-a/b)) of (31), as plain Python."""
        return float(getattr(polach.spin_factor, "py_func", polach.spin_factor)(a_over_b))

    def linear_constants(self, P: Any) -> tuple[float, float, float]:
        return _chi(P)  # Polach's law tends to Kalker's at small creepage (tests/test_contact.py)


@dataclass(frozen=True)
class _Kalker:
    name: str = "kalker"
    forces: Any = kalker_forces

    def spin_factor(self, a_over_b: float) -> float:
        return 1.0  # no saturation, no spin correction

    def linear_constants(self, P: Any) -> tuple[float, float, float]:
        return _chi(P)


POLACH: ContactLaw = _Polach()
KALKER: ContactLaw = _Kalker()
#: The laws by name, and the one each model uses.
LAWS: dict[str, ContactLaw] = {law.name: law for law in (KALKER, POLACH)}
MODEL_LAW: dict[str, ContactLaw] = {"linear": KALKER, "nonlinear": POLACH}
NONLINEAR = MODEL_LAW["nonlinear"]
LINEAR = MODEL_LAW["linear"]
#: The non-linear model's law, compiled into ``safety``'s force rebuild (a module-level name for numba).
nonlinear_forces = NONLINEAR.forces

__all__ = ["KALKER", "LAWS", "LINEAR", "MODEL_LAW", "NONLINEAR", "POLACH", "ContactLaw", "kalker_forces",
           "nonlinear_forces"]
