"""Following-sequence design (``robosquad design``, thesis 3.4 and fig. 30).

Given a formation and the sensor range: :mod:`.candidates` enumerates or searches
follow graphs and rejects unusable links; they are ranked by a model of how sensing
noise propagates down a graph (:mod:`.loop`, the following law linearised, on a straight
path; :mod:`.predict`'s fitted noise model as the screen and on a turning path;
:mod:`.turn`, a noise-free run with noise-reduced wheel bounds, studied on the "8";
:mod:`.simrank`, a short simulation of each of the noise model's best, ``--model sim``);
:mod:`.validate` simulates candidates through :mod:`robosquad.api` with common seeds,
:mod:`.report` and :mod:`.plot` write the results. The models and their measured rank
correlations: ``docs/design.md``.
"""

from .candidates import DesignError, Formation, Graph, check_graph, describe, usable_leaders
from .core import Candidate, Options, run_design, thesis_sequences
from .loop import LoopParams, loop_error, loop_params
from .predict import (
    COEFFICIENTS,
    LAG_COEFFICIENTS,
    RANK_MODEL,
    Coefficients,
    RankModel,
    lag_offsets,
    predicted_error,
    rank_features,
    ranked_error,
)
from .report import summary, table, write_outputs
from .source import from_scenario, from_template, resolve
from .turn import TURN_STUDY, turn_error, turn_prediction, turn_study
from .validate import (
    calibrate,
    candidate_scenario,
    fit_lag,
    fit_turn,
    lag_study,
    ranking_study,
    seed_reliability,
)

__all__ = [
    "COEFFICIENTS",
    "LAG_COEFFICIENTS",
    "RANK_MODEL",
    "TURN_STUDY",
    "Candidate",
    "Coefficients",
    "DesignError",
    "Formation",
    "Graph",
    "LoopParams",
    "Options",
    "RankModel",
    "calibrate",
    "fit_lag",
    "fit_turn",
    "lag_offsets",
    "lag_study",
    "loop_error",
    "loop_params",
    "candidate_scenario",
    "check_graph",
    "describe",
    "from_scenario",
    "from_template",
    "predicted_error",
    "rank_features",
    "ranked_error",
    "ranking_study",
    "resolve",
    "run_design",
    "seed_reliability",
    "summary",
    "table",
    "thesis_sequences",
    "turn_error",
    "turn_prediction",
    "turn_study",
    "usable_leaders",
    "write_outputs",
]
