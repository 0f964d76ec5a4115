"""The registry of reproduced figures: one module per figure, listed here once.

``robosquad reproduce`` runs, analyses, plots and grades whatever is in
:data:`REGISTRY`; adding a figure means adding a module with a ``FIGURE`` and a line
below (and its setup in ``data/figures.yaml``).
"""

from __future__ import annotations

from ..figure import Claim, Figure
from . import fig10, fig23, fig24, fig25, fig27, fig29, fig31

#: figure id -> figure, in the thesis' order (the order of ``reproduce all``)
REGISTRY: dict[str, Figure] = {
    f.id: f
    for f in (
        fig10.FIGURE,
        fig23.FIGURE,
        fig24.FIGURE,
        fig25.FIGURE,
        fig27.FIGURE,
        fig29.FIGURE,
        fig31.FIGURE,
    )
}
FIGURES: tuple[str, ...] = tuple(REGISTRY)


def claims() -> list[tuple[str, Claim]]:
    """Every figure's claims as (owning figure, claim), in the order of the thesis
    figures they are about (fig 17/18 is read on fig 29's runs but comes before 23)."""
    pairs = [(fid, c) for fid, f in REGISTRY.items() for c in f.claims]
    return sorted(pairs, key=lambda p: p[1].thesis_figure)
