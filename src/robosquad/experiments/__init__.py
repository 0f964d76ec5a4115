"""Reproductions of Tang (1995), chapter 5 (``robosquad reproduce``).

:mod:`.thesis` holds the one parameter set; ``data/figures.yaml`` each figure's setup;
:mod:`.figure` what a figure is; :mod:`.figures` the registry, one module per figure
(plan, analysis, plot, claims); :mod:`.runs` merges their runs into one sweep;
:mod:`.driver` drives it all; :mod:`.report` writes ``report.md``; :mod:`.sensitivity`
reruns every claim over the thesis' unreported choices; :mod:`.regime` over the cap scale;
:mod:`.radio` asks figs 23-24's question of a lossy, late radio.
"""

from .driver import reproduce
from .figures import FIGURES, REGISTRY
from .radio import run_radio
from .regime import run_regime
from .report import SensitivityFileError
from .sensitivity import run_sensitivity
from .thesis import REGIMES

__all__ = ["FIGURES", "REGIMES", "REGISTRY", "SensitivityFileError", "reproduce",
           "run_radio", "run_regime", "run_sensitivity"]
