"""Reproductions of Tang (1995), chapter 5 (``robosquad reproduce``).

:mod:`.thesis` holds the one parameter set; ``data/figures.yaml`` each figure's setup;
:mod:`.figures` runs and analyses them; :mod:`.report` writes ``report.md``.
"""

from .figures import FIGURES, reproduce

__all__ = ["FIGURES", "reproduce"]
