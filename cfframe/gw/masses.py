"""The paper's standard binary: two 1.4 M_sun stars, their chirp mass, the Hz axis.

Converts the code's chirp-mass units (``M_ch f``) to Hz for Fig. 19's upper axis.
"""

from __future__ import annotations

from ..units import MSUN_S

__all__ = ["NS_MASS_MSUN", "chirp_mass_msun_for_equal_stars", "hz_per_inverse_chirp_mass"]

#: The paper's standard model: each star has ADM mass 1.4 M_sun (Fig. 19's Hz axis).
NS_MASS_MSUN = 1.4


def chirp_mass_msun_for_equal_stars(mass_msun: float = NS_MASS_MSUN) -> float:
    """M_ch = 2^(-1/5) m for two stars of mass m (1.2188 M_sun for 1.4 M_sun stars)."""
    return mass_msun * 2.0 ** -0.2


def hz_per_inverse_chirp_mass(mass_msun: float = NS_MASS_MSUN) -> float:
    """Hz of ``M_ch f = 1`` for two stars of ``mass_msun`` each (Fig. 19's upper axis)."""
    return 1.0 / (chirp_mass_msun_for_equal_stars(mass_msun) * MSUN_S)
