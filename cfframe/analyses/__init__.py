"""Scene analyses: per-scene comparisons, figures and headline numbers.

An analysis is named in a scene's ``[analysis]`` table (``kind = "..."``), found by entry
point (group ``cfframe.analyses``) and follows the run (see :mod:`.base`).

* :mod:`.base`: the :class:`Analysis` base class and the lookup by kind
  (:func:`register_analysis`, :func:`analysis_kinds`, :func:`get_analysis`,
  :func:`analyses`);
* :mod:`.tov_star`: ``tov_star``, the OV-star runs OV1-OV3 (paper Sec. IV A, Figs. 3-4);
* :mod:`.dust_collapse`: ``dust_collapse``, the dust-collapse runs DC5, DC10, DC50 against
  Oppenheimer-Snyder (Sec. IV B, Figs. 5-6);
* :mod:`.measures`: what the built-ins measure with (relative errors, oscillation period);
* :mod:`.headline`: the headline dict, time-dependent numbers as records
  (:class:`Headline`, :class:`Records`, :func:`time_record`, :func:`flat_numbers`).
"""

from __future__ import annotations

from .base import GROUP, Analysis, analyses, analysis_kinds, get_analysis, register_analysis
from .dust_collapse import DustCollapseAnalysis, DustCollapseOptions
from .headline import Headline, Records, flat_numbers, time_record
from .measures import fit_oscillation_period, relative_errors
from .tov_star import TOVStarAnalysis, TOVStarOptions

__all__ = ["Analysis", "GROUP", "register_analysis", "analysis_kinds", "get_analysis",
           "analyses", "TOVStarAnalysis", "TOVStarOptions", "DustCollapseAnalysis",
           "DustCollapseOptions", "fit_oscillation_period", "relative_errors", "Headline",
           "Records", "time_record", "flat_numbers"]
