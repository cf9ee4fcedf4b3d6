"""Pure numbers of the viscoelastic kinetic theory, computed from their closed forms.

All from Brilliantov & Pöschel, "Granular Gases - the early stage" (LNP 2001, p. 408),
referred to below as [BP01], with the corrections of ``docs/theory.md``.
The printed decimals are kept only for the tests (``PRINTED``); the code uses the closed forms.
"""

from __future__ import annotations

from math import gamma, pi, sqrt

#: First coefficient of the restitution series, [BP01] eq. (5):
#: C1 = Gamma(3/5) sqrt(pi) / (2^(1/5) 5^(2/5) Gamma(21/10)).
C1: float = gamma(3 / 5) * sqrt(pi) / (2 ** (1 / 5) * 5 ** (2 / 5) * gamma(21 / 10))

#: Second coefficient of the restitution series, [BP01] eq. (5): C2 = (3/5) C1^2.
C2: float = 3 / 5 * C1**2

#: omega_0 = 2 sqrt(2 pi) 2^(1/10) Gamma(21/10) C1, [BP01] after eq. (24).
omega0: float = 2 * sqrt(2 * pi) * 2 ** (1 / 10) * gamma(21 / 10) * C1

#: omega_1 = sqrt(2 pi) 2^(1/5) Gamma(16/5) C1^2, [BP01] after eq. (24).
omega1: float = sqrt(2 * pi) * 2 ** (1 / 5) * gamma(16 / 5) * C1**2

#: q0 = 2^(1/5) Gamma(21/10) C1 / 8, [BP01] after eq. (28).
q0: float = 2 ** (1 / 5) * gamma(21 / 10) * C1 / 8

#: q1 = 2^(1/10) omega_1 / omega_0, [BP01] after eq. (28).
q1: float = 2 ** (1 / 10) * omega1 / omega0

#: r0 = 2 / (3 sqrt(2 pi)): prefactor of da2/dt per tau_c(0) ([BP01] eq. (27)).
r0: float = 2 / (3 * sqrt(2 * pi))

#: b0 = B tau_c(0) / u^(1/2) = sqrt(2) / (4 sqrt(pi)) = (3/4) r0: the collision factor of
#: du/dt = -(2/3) B u mu2 per tau_c(0) (docs/theory.md, "The moment equations").
b0: float = 0.75 * r0

#: B_01 = 4 sqrt(2 pi): elastic part of mu_4, [BP01] eq. (25).
B01: float = 4 * sqrt(2 * pi)

#: h = 2^(1/10) (B_10 - 5 A_10) / B_01 with A_10 = omega_0, B_10 = (56/10) omega_0, [BP01]
#: after eq. (31).  The printed denominator "16 pi" is a misprint (docs/theory.md, item 2):
#: only B_01 = 4 sqrt(2 pi) reproduces the printed value 0.415964.
h: float = 2 ** (1 / 10) * (56 / 10 * omega0 - 5 * omega0) / B01

#: The decimals as printed in [BP01] (for tests only).  omega0 and omega1 are printed
#: slightly off (docs/theory.md, item 1: closed forms give 6.48567 and 9.28579).
PRINTED: dict[str, float] = {
    "C1": 1.1534,
    "C2": 0.7982,
    "omega0": 6.48562,
    "omega1": 9.28569,
    "q0": 0.173318,
    "q1": 1.53445,
    "h": 0.415964,
}

#: Unit (astropy string) of ``A alpha^(2/5) = delta / T0^(1/10)``, i.e. (s/m)^(1/5)
#: (docs/theory.md, "Objects and normalisation").
A_ALPHA25_UNIT: str = "s(1/5) / m(1/5)"

__all__ = ["C1", "C2", "omega0", "omega1", "q0", "q1", "r0", "b0", "B01", "h", "PRINTED",
           "A_ALPHA25_UNIT"]
