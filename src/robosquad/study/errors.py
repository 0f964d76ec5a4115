"""The study kit's one error family.

:class:`SpecError` is bad input: a spec that does not validate, or names a scenario,
a path or a metric that does not fit. ``str(err)`` names the spec file, what kind of
spec it is, and one line per problem with its field path; it is a
:class:`~robosquad.scenario.ScenarioError`, so every front end reports it the way it
reports a bad scenario (exit status 2 on the command line). Each study front end
names its own kind (``SweepError``, ``CompareError``, ``TuneError``) by subclassing
it with nothing but ``what``.

:class:`StoreError` is an output folder that a run may not use: a results database
that is unreadable, holds other runs, or was made with other settings.
"""

from __future__ import annotations

from ..scenario import ScenarioError

__all__ = ["SpecError", "StoreError"]


class SpecError(ScenarioError):
    """Invalid study input; ``str(err)`` names the spec file and each bad field's path."""

    #: what the message calls the spec ("invalid sweep spec")
    what = "study spec"

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  {p}" for p in self.problems)
        ValueError.__init__(self, f"{source}: invalid {self.what}\n{lines}")


class StoreError(RuntimeError):
    """An output folder (its results database or study) that this run may not use."""
