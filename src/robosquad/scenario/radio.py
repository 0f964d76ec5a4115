"""The radio's loss models (``communication.loss``), shared by the scenario model
and its events (docs/model.md, "Radio")."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag


def _not_bool(v: Any) -> Any:
    if isinstance(v, bool):
        raise ValueError(f"expected a number, got {v!r}")
    return v


#: a probability (not a bool)
Probability = Annotated[float, BeforeValidator(_not_bool), Field(ge=0.0, le=1.0,
                                                                 allow_inf_nan=False)]
#: what a follower uses when no fresh message came from a leader this tick
FALLBACKS: Final = ("estimate", "last")
Fallback = Literal["estimate", "last"]


class BurstLoss(BaseModel):
    """Bursty packet loss: a two-state (Gilbert-Elliott) channel per follow link,
    stepped every tick; a message is lost with ``loss_in_bad`` in the bad state and
    never in the good one (docs/model.md, "Radio")."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    model: Literal["burst"]
    p_good_to_bad: Probability = Field(description="per tick, good -> bad")
    p_bad_to_good: Annotated[Probability, Field(gt=0.0)] = Field(
        description="per tick, bad -> good (mean time in the bad state: 1 / this, ticks)")
    loss_in_bad: Probability = Field(1.0, description="loss probability in the bad state")


def _loss_kind(v: Any) -> str:
    # a number is the independent loss rate; a mapping (or model) a loss model
    return "burst" if isinstance(v, Mapping | BurstLoss) else "rate"


#: ``communication.loss``: a probability per message, or a bursty loss model
Loss = Annotated[
    Annotated[Probability, Tag("rate")] | Annotated[BurstLoss, Tag("burst")],
    Discriminator(_loss_kind),
]
