"""The template syntax of scenario files: its pydantic models and its expansion.

A file may describe its robots one by one (the plain model: every follower lists
its ``follow`` records with distance and angle), or declare a shape and a follow
graph and let robosquad derive the records::

    formation:
      template: grid          # any shape of robosquad.scenario.templates
      rows: 3
      cols: 2
      spacing: 1.0            # m between neighbouring slots
      origin: [0.0, 0.0]      # world position of the first robot at the start, m
      heading: 0.0            # initial heading of the whole formation, deg
      jitter: 0.0             # uniform half-width on initial x and y, m
      heading_jitter: 0.0     # uniform half-width on initial headings, deg
      jitter_seed: 0
      ids: [0, 1, 2, 3, 4, 5] # robot ids in slot order (default 0, 1, ...)
    follow:
      template: two-leader    # chain | nearest | two-leader | complete | triangle
      # or explicit edges, by robot id:  edges: {1: [0], 2: [0], 3: [1, 2]}
      group_leaders: [0]      # ids that follow nobody (default: the first robot)
    robots:                   # optional per-robot additions, matched by id
      - id: 0
        path: {template: "8", radius: 6.0, speed: 0.3}

Instead of ``template`` the shape may be given slot by slot:
``formation: {slots: {0: [0, 0], 1: [-1, 0]}}`` (formation frame, +x ahead, +y
left); with a ``follow`` section the robots are then derived from those slots.

Per-robot entries may set ``path``, ``physics``, ``behaviors``, ``law``, ``pose``
(override the derived start pose) and ``follow``: a list of leader records whose
``distance`` and ``angle`` may be omitted (derived from the shape) or given
explicitly, in which case they must agree with the shape (to 1 mm at the slot).

A ``path`` anywhere may itself be a template (``{template: "L", leg1: 10, ...}``,
see :mod:`robosquad.scenario.paths`); it is expanded from that robot's start pose.

Two steps, kept apart:

* :class:`ScenarioFile` validates the file as written. The sections are pydantic
  models (one per family of shapes, the slot form, the follow section, the
  per-robot entries), so types, ranges and unknown keys are pydantic's errors at
  the file's own field paths; ``mode="before"`` validators read the short forms
  (``follow: chain``, ``edges: [[1, 0], ...]``, a leader given by its id). Its
  ``mode="after"`` validator checks what no single section can: ids against the
  shape's size, the follow graph (unknown ids, orphans, cycles), and explicit
  offsets against the slots.
* :func:`expand_scenario` then only does geometry: it places the slots, derives the
  follow records and start poses, expands path templates, and returns a plain
  mapping for :class:`~robosquad.scenario.model.Scenario`.

:func:`thesis_scenario` builds the thesis' groups A-C on its "1"/"L"/"8" paths in
this syntax. Front ends (sweeps, viewer) call :func:`expand_scenario`, or
:func:`~robosquad.scenario.loader.load_scenario`, which calls it and renders every
:class:`pydantic.ValidationError` as ``field.path: message`` lines.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Tag,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from .graph import expected_ids, find_cycle
from .model import (
    MAX_ROBOT_ID,
    BehaviorSwitchesOverride,
    LawName,
    Path,
    RobotPhysicsOverride,
    RobotTable,
)
from .paths import THESIS_PATHS, expand_path, path_duration
from .templates import (
    GRAPHS,
    SHAPES,
    THESIS_GROUPS,
    TemplateError,
    canonical,
    follow_arrays,
    follow_graph,
    initial_pose_array,
    leader_rows,
    offset_of,
    shape_slots,
)

__all__ = [
    "FollowSection",
    "FollowSpec",
    "RobotEntry",
    "ScenarioFile",
    "SlotsShape",
    "expand_scenario",
    "thesis_scenario",
]

#: keys of ``formation:`` that place the shape in the world rather than describe it
PLACEMENT_KEYS = ("origin", "heading", "jitter", "heading_jitter", "jitter_seed", "ids")
TOL_DISTANCE = 1e-3  # m: an explicit offset may miss its slot by this much


# --------------------------------------------------------------------------- value types
def _integer(v: Any) -> Any:
    # YAML 1.0 or a bool would pass pydantic's lax int; neither is a count or an id
    if isinstance(v, bool) or not isinstance(v, int | np.integer):
        raise ValueError(f"expected an integer, got {v!r}")
    return int(v)


def _number(v: Any) -> Any:
    # a quoted "1.5" or a bool would pass pydantic's lax float; a file means neither
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise ValueError(f"expected a number, got {v!r}")
    return v


Int = Annotated[int, BeforeValidator(_integer)]
Real = Annotated[float, BeforeValidator(_number), Field(allow_inf_nan=False)]
NonNeg = Annotated[Real, Field(ge=0)]
RobotId = Annotated[Int, Field(ge=0)]
#: a key of ``slots:`` or ``edges:``; YAML gives ints, JSON-like mappings strings
KeyId = Annotated[int, Field(ge=0)]
Count = Annotated[Int, Field(ge=1, le=1_000_000)]
ArmAngle = Annotated[Real, Field(gt=0, lt=90)]
Side = Literal["left", "right"]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


# --------------------------------------------------------------------------- formation
class _Placed(_Section):
    """Where the shape starts in the world (all shapes and the slot form)."""

    origin: tuple[Real, Real] = Field(
        (0.0, 0.0), description="world position of the first robot at the start, m"
    )
    heading: Real = Field(0.0, description="initial heading of the whole formation, deg")
    jitter: NonNeg = Field(0.0, description="uniform half-width on initial x and y, m")
    heading_jitter: NonNeg = Field(0.0, description="uniform half-width on initial headings, deg")
    jitter_seed: Annotated[Int, Field(ge=0)] = Field(0, description="seed of the jitter")


class _Shape(_Placed):
    """A named shape; subclasses add the parameters of their family of shapes."""

    template: str = Field(description="shape name (robosquad.scenario.templates)")
    spacing: Annotated[Real, Field(gt=0)] = Field(1.0, description="m between neighbouring slots")
    ids: list[RobotId] | None = Field(None, description="robot ids in slot order")

    def slots(self) -> np.ndarray:
        """The shape's slots, ``(n, 2)`` in the formation frame; slot 0 at the origin."""
        skip = {"template", "spacing", "count", *PLACEMENT_KEYS}
        # unset parameters are left out so that the builders' defaults apply
        params = {k: v for k, v in self if k not in skip and v is not None}
        return shape_slots(
            self.template, getattr(self, "count", None), spacing=self.spacing, **params
        )


class LineShape(_Shape):
    template: Literal["column", "front", "closed-line"]
    count: Count = Field(description="number of robots")


class ArmShape(_Shape):
    template: Literal["v", "inverted-v", "branched-v"]
    count: Count = Field(description="number of robots")
    angle: ArmAngle | None = Field(None, description="arm angle from the direction of motion, deg")


class EchelonShape(_Shape):
    template: Literal["echelon"]
    count: Count = Field(description="number of robots")
    angle: ArmAngle | None = Field(None, description="arm angle from the direction of motion, deg")
    side: Side | None = Field(None, description="side the line trails to (default right)")


class HookShape(_Shape):
    template: Literal["j", "inverted-j"]
    count: Count = Field(description="number of robots")
    angle: ArmAngle | None = Field(None, description="arm angle from the direction of motion, deg")
    hook: Annotated[Int, Field(ge=0)] | None = Field(None, description="robots on the short arm")
    side: Side | None = Field(None, description="side of the short arm (default left)")

    @model_validator(mode="after")
    def _hook_fits(self) -> HookShape:
        room = (self.count - 1) // 2
        if self.hook is not None and self.count > 1 and self.hook > room:
            raise ValueError(
                f"hook: expected 0 <= hook <= (count - 1) // 2 = {room}, got {self.hook}"
            )
        return self


class GridShape(_Shape):
    template: Literal["grid"]
    cols: Count = Field(description="files, left to right")
    rows: Count | None = Field(None, description="ranks, front to back")
    count: Count | None = Field(None, description="number of robots (default rows x cols)")

    @model_validator(mode="after")
    def _fits(self) -> GridShape:
        if self.rows is None and self.count is None:
            raise ValueError("rows: shape 'grid' needs 'rows' (or 'count')")
        if self.rows is not None and self.count is not None and self.count > self.rows * self.cols:
            raise ValueError(f"count: count {self.count} does not fit in {self.rows} x {self.cols}")
        return self


class PyramidShape(_Shape):
    template: Literal["pyramid"]
    rows: Count | None = Field(None, description="rows of 1, 2, 3, ... robots")
    count: Count | None = Field(None, description="number of robots (default a full pyramid)")

    @model_validator(mode="after")
    def _sized(self) -> PyramidShape:
        if self.rows is None and self.count is None:
            raise ValueError("rows: shape 'pyramid' needs 'rows' (or 'count')")
        return self


class TriangleShape(_Shape):
    template: Literal["triangle"]
    count: Int | None = Field(None, description="6 (the triangle of the thesis' figure 5)")

    @field_validator("count")
    @classmethod
    def _six(cls, v: int | None) -> int | None:
        if v is not None and v != 6:
            raise ValueError(f"shape 'triangle' (figure 5) has 6 robots, got count {v}")
        return v


class SlotsShape(_Placed):
    """The shape slot by slot: ``{robot id: [x, y]}`` in the formation frame."""

    slots: dict[KeyId, tuple[Real, Real]] = Field(
        min_length=1, description="robot id -> [x, y] in the formation frame, m"
    )
    ids: list[RobotId] | None = None

    @field_validator("ids")
    @classmethod
    def _no_ids(cls, v: list[int] | None) -> list[int] | None:
        if v is not None:
            raise ValueError("not allowed with 'slots' (the slot keys are the ids)")
        return v


_SHAPE_FAMILIES: tuple[type[_Shape], ...] = (
    LineShape,
    ArmShape,
    EchelonShape,
    HookShape,
    GridShape,
    PyramidShape,
    TriangleShape,
)
#: shape name -> the union tag of its model
_SHAPE_TAG: dict[str, str] = {
    name: family.__name__
    for family in _SHAPE_FAMILIES
    for name in family.model_fields["template"].annotation.__args__  # type: ignore[union-attr]
}
if set(_SHAPE_TAG) != set(SHAPES):  # pragma: no cover - a shape added without its model
    raise RuntimeError(
        f"shape models and builders disagree: {sorted(set(SHAPES) ^ set(_SHAPE_TAG))}"
    )


def _formation_kind(v: Any) -> str | None:
    if isinstance(v, BaseModel):
        return type(v).__name__
    if isinstance(v, Mapping):
        if "template" in v:
            return _SHAPE_TAG.get(v["template"])
        if "slots" in v:
            return "SlotsShape"
    return None


Formation = Annotated[
    Annotated[LineShape, Tag("LineShape")]
    | Annotated[ArmShape, Tag("ArmShape")]
    | Annotated[EchelonShape, Tag("EchelonShape")]
    | Annotated[HookShape, Tag("HookShape")]
    | Annotated[GridShape, Tag("GridShape")]
    | Annotated[PyramidShape, Tag("PyramidShape")]
    | Annotated[TriangleShape, Tag("TriangleShape")]
    | Annotated[SlotsShape, Tag("SlotsShape")],
    Discriminator(
        _formation_kind,
        custom_error_type="variant_unknown",
        custom_error_message="expected 'template: <shape>' or a non-empty 'slots: {id: [x, y]}' "
        "mapping",
    ),
]


# --------------------------------------------------------------------------- follow
def _edges_kind(v: Any) -> str | None:
    if isinstance(v, Mapping):
        return "mapping"
    if isinstance(v, list | tuple):
        return "pairs"
    return None


def _as_list(v: Any) -> Any:
    # ``1: 0`` is short for ``1: [0]``
    return [v] if isinstance(v, int | np.integer) and not isinstance(v, bool) else v


Edges = Annotated[
    Annotated[dict[KeyId, Annotated[list[RobotId], BeforeValidator(_as_list)]], Tag("mapping")]
    | Annotated[list[tuple[RobotId, RobotId]], Tag("pairs")],
    Discriminator(
        _edges_kind,
        custom_error_type="variant_unknown",
        custom_error_message="expected {follower: [leaders]} or [[follower, leader], ...]",
    ),
]


class FollowSection(_Section):
    """``follow:`` -- a follow-graph template or explicit edges, by robot id."""

    template: str | None = Field(None, description="follow-graph template name")
    edges: Edges | None = Field(None, description="{follower: [leaders]} or [[follower, leader]]")
    group_leaders: list[RobotId] | None = Field(
        None, min_length=1, description="ids that follow nobody (default: the first robot)"
    )
    ratio: Annotated[Real, Field(ge=1)] | None = Field(
        None, description="two-leader: keep a second leader up to ratio x as far"
    )

    @model_validator(mode="before")
    @classmethod
    def _short_form(cls, v: Any) -> Any:
        if isinstance(v, str):
            return {"template": v}
        if not isinstance(v, Mapping | BaseModel):
            raise ValueError(
                "expected a follow template name or a mapping with 'template' or 'edges', "
                f"got {v!r}"
            )
        return v

    @field_validator("template")
    @classmethod
    def _known_template(cls, v: str | None) -> str | None:
        if v is None:
            return v
        try:
            return canonical(v, GRAPHS, "follow template")
        except TemplateError as exc:
            raise ValueError(str(exc)) from None

    @model_validator(mode="after")
    def _one_kind(self) -> FollowSection:
        if (self.template is None) == (self.edges is None):
            raise ValueError("expected exactly one of 'template' or 'edges'")
        if self.ratio is not None and self.template != "two-leader":
            raise ValueError("ratio: only used with 'template: two-leader'")
        return self


# --------------------------------------------------------------------------- robots
class FollowSpec(_Section):
    """A leader record of a per-robot entry; ``distance`` and ``angle`` may be derived."""

    robot: RobotId = Field(description="id of the leader")
    distance: Annotated[NonNeg, Field(le=1e6)] | None = Field(None, description="d2, m")
    angle: Real | None = Field(None, description="gamma, degrees in the leader frame")
    weight: Annotated[Real, Field(gt=0, le=1e6)] | None = Field(
        None, description="W_i of the weighted mean (3.3)"
    )

    @model_validator(mode="before")
    @classmethod
    def _short_form(cls, v: Any) -> Any:
        if isinstance(v, int | np.integer) and not isinstance(v, bool):
            return {"robot": v}
        if not isinstance(v, Mapping | BaseModel):
            raise ValueError(f"expected a leader id or {{robot: id, ...}}, got {v!r}")
        return v

    @model_validator(mode="after")
    def _both_or_neither(self) -> FollowSpec:
        if (self.distance is None) != (self.angle is None):
            raise ValueError("give both 'distance' and 'angle', or neither")
        return self


def _path_kind(v: Any) -> str:
    return "template" if isinstance(v, Mapping) and "template" in v else "plain"


def _check_path_template(spec: dict[str, Any]) -> dict[str, Any]:
    """A path template's parameters, checked by expanding it from the origin once."""
    try:
        # the start pose moves the points but never decides whether the template is valid
        expand_path(spec, (0.0, 0.0, 0.0))
    except TemplateError as exc:
        raise ValueError(f"{exc.field}: {exc}" if exc.field else str(exc)) from None
    return spec


PathEntry = Annotated[
    Annotated[dict[str, Any], AfterValidator(_check_path_template), Tag("template")]
    | Annotated[Path, Tag("plain")],
    Discriminator(_path_kind),
]


class RobotEntry(_Section):
    """An entry of ``robots:`` as written: a plain robot, or additions to a derived one."""

    id: RobotId = Field(description="which robot this entry is for")
    pose: tuple[Real, Real, Real] | None = Field(None, description="x (m), y (m), heading (deg)")
    follow: list[FollowSpec] | None = Field(None, description="leader records")
    path: PathEntry | None = Field(None, description="goal behavior of a group leader")
    physics: RobotPhysicsOverride | None = None
    behaviors: BehaviorSwitchesOverride | None = None
    law: LawName | None = None


# --------------------------------------------------------------------------- the file
@dataclass(frozen=True)
class Layout:
    """What the checks of a template-form file derived: the geometry's inputs."""

    slots: np.ndarray  # (n, 2), formation frame, in slot order
    ids: list[int]  # robot id of each slot
    leaders: list[list[int]]  # slot indices each robot follows, from the follow section
    explicit: bool  # the slots were given one by one


def _problems(lines: list[str]) -> PydanticCustomError:
    """Several located problems at once (the loader prints one line each)."""
    return PydanticCustomError(
        "template_problems", "{first}", {"first": lines[0], "problems": tuple(lines)}
    )


class ScenarioFile(BaseModel):
    """A scenario file as written: the template sections as models, the rest passed on.

    Sections other than ``formation``, ``follow`` and ``robots`` are validated by
    :class:`~robosquad.scenario.model.Scenario` after the expansion (unchanged, so
    their field paths are the file's).
    """

    model_config = ConfigDict(extra="allow")

    formation: Formation | None = None
    follow: FollowSection | None = None
    robots: list[RobotEntry] | None = None
    _layout: Layout | None = PrivateAttr(None)

    @field_validator("formation", mode="before")
    @classmethod
    def _known_shape(cls, v: Any) -> Any:
        if isinstance(v, Mapping) and "template" in v:
            try:
                return {**v, "template": canonical(v["template"], SHAPES, "formation template")}
            except TemplateError as exc:
                raise ValueError(f"template: {exc}") from None
        return v

    @property
    def layout(self) -> Layout | None:
        """Slots, ids and follow graph of a template-form file; None for the plain form."""
        return self._layout

    @model_validator(mode="after")
    def _cross_check(self) -> ScenarioFile:
        if "follow" in self.model_fields_set and self.formation is None:
            raise ValueError(
                "follow: a follow-graph section needs a 'formation' section (template or slots)"
            )
        if not (isinstance(self.formation, _Shape) or "follow" in self.model_fields_set):
            return self  # the plain form: the Scenario model checks the robots
        assert self.formation is not None
        slots, ids = self._slots_and_ids(self.formation)
        leaders = self._follow_graph(slots, ids)
        self._check_entries(slots, ids, leaders)
        self._layout = Layout(slots, ids, leaders, isinstance(self.formation, SlotsShape))
        return self

    @staticmethod
    def _slots_and_ids(form: _Shape | SlotsShape) -> tuple[np.ndarray, list[int]]:
        if isinstance(form, SlotsShape):
            pts = np.array([list(xy) for xy in form.slots.values()], dtype=float)
            return pts.reshape(-1, 2), list(form.slots)
        try:
            slots = form.slots()
        except TemplateError as exc:  # the models admit only what the builders accept
            raise _problems([f"formation.{exc.field or 'template'}: {exc}"]) from None
        n = len(slots)
        if form.ids is None:
            return slots, list(range(n))
        ids = list(form.ids)
        if len(ids) != n:
            raise _problems([f"formation.ids: expected {n} ids (one per slot), got {len(ids)}"])
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise _problems([f"formation.ids: duplicate ids {dup}"])
        return slots, ids

    def _follow_graph(self, slots: np.ndarray, ids: list[int]) -> list[list[int]]:
        """Leader slot indices of each robot, from the follow section."""
        follow = self.follow or FollowSection(template="nearest")
        index = {rid: k for k, rid in enumerate(ids)}
        heads = follow.group_leaders or [ids[0]]
        bad = [
            f"follow.group_leaders[{j}]: unknown robot id {h}; {expected_ids(ids)}"
            for j, h in enumerate(heads)
            if h not in index
        ]
        if bad:
            raise _problems(bad)
        head_idx = [index[h] for h in heads]
        if follow.template is not None:
            if ids[0] not in heads:
                raise _problems(
                    [
                        f"follow.group_leaders: with a template the first robot ({ids[0]}) "
                        "leads the group"
                    ]
                )
            if follow.template == "triangle" and len(ids) != 6:
                raise _problems(
                    [f"follow.template: follow graph 'triangle' needs 6 robots, got {len(ids)}"]
                )
            params = {"ratio": follow.ratio} if follow.ratio is not None else {}
            try:
                return follow_graph(follow.template, slots, group_leaders=head_idx, **params)
            except TemplateError as exc:
                raise _problems([f"follow.{exc.field or 'template'}: {exc}"]) from None
        return self._edge_graph(follow, ids, index, head_idx)

    @staticmethod
    def _edge_graph(
        follow: FollowSection, ids: list[int], index: dict[int, int], head_idx: list[int]
    ) -> list[list[int]]:
        edges = follow.edges
        if isinstance(edges, dict):
            items = [(f"follow.edges.{f}", f, ls) for f, ls in edges.items()]
        else:
            assert edges is not None
            items = [(f"follow.edges[{j}]", f, [ld]) for j, (f, ld) in enumerate(edges)]
        leaders: list[list[int]] = [[] for _ in ids]
        bad: list[str] = []
        for where, f, ls in items:
            if f not in index:
                bad.append(f"{where}: unknown robot id {f}; {expected_ids(ids)}")
                continue
            for ld in ls:
                if ld not in index:
                    bad.append(f"{where}: unknown leader id {ld}; {expected_ids(ids)}")
                elif ld == f:
                    bad.append(f"{where}: robot {f} cannot follow itself")
                elif index[ld] not in leaders[index[f]]:
                    leaders[index[f]].append(index[ld])
            if index[f] in head_idx and leaders[index[f]]:
                bad.append(
                    f"{where}: robot {f} is a group leader (follow.group_leaders) "
                    "and cannot follow others"
                )
        if bad:
            raise _problems(bad)
        orphans = [ids[k] for k in range(len(ids)) if not leaders[k] and k not in head_idx]
        if orphans:
            shown = ", ".join(map(str, orphans[:10])) + (" ..." if len(orphans) > 10 else "")
            raise _problems(
                [
                    f"follow.edges: robots {shown} have no leader; give them edges or list them "
                    "in follow.group_leaders"
                ]
            )
        return leaders

    def _check_entries(self, slots: np.ndarray, ids: list[int], leaders: list[list[int]]) -> None:
        """Per-robot entries: known and unique ids, leaders, offsets that fit the shape."""
        index = {rid: k for k, rid in enumerate(ids)}
        seen: dict[int, int] = {}
        bad: list[str] = []
        changed: dict[int, list[int]] = {}  # the leaders of the entries that list them
        overridden: dict[int, int] = {}
        for k, entry in enumerate(self.robots or []):
            where = f"robots[{k}]"
            if entry.id not in index:
                bad.append(f"{where}.id: no robot {entry.id} in the formation; {expected_ids(ids)}")
                continue
            if entry.id in seen:
                bad.append(
                    f"{where}.id: robot {entry.id} has two entries (also robots[{seen[entry.id]}])"
                )
                continue
            seen[entry.id] = k
            if entry.follow is not None:
                bad += _check_records(where, entry.id, entry.follow, slots, index)
                changed[entry.id] = [spec.robot for spec in entry.follow]
                overridden[entry.id] = k
            follows = changed.get(entry.id, leaders[index[entry.id]])
            if entry.path is not None and follows:
                bad.append(
                    f"{where}.path: robot {entry.id} follows other robots; only group leaders "
                    "(no follow entries) take a path"
                )
        if bad:
            raise _problems(bad)
        if not overridden and (self.follow is None or self.follow.template is not None):
            return  # a template's leaders come before their followers: no cycle
        final = {rid: [ids[j] for j in leaders[k]] for k, rid in enumerate(ids)} | changed
        cycle = find_cycle(final)
        if cycle is not None:
            chain = " -> ".join(map(str, cycle))
            mine = [overridden[r] for r in cycle if r in overridden]
            where = f"robots[{min(mine)}].follow" if mine else "follow.edges"
            raise _problems(
                [
                    f"{where}: the follow graph must be a partial order, but robots "
                    f"{sorted(set(cycle))} form a cycle ({chain}, read 'follows')"
                ]
            )


def _check_records(
    where: str, rid: int, specs: list[FollowSpec], slots: np.ndarray, index: dict[int, int]
) -> list[str]:
    """Leaders of an explicit ``follow`` list exist, differ, and any offset fits the shape."""
    bad: list[str] = []
    me = slots[index[rid]]
    listed: set[int] = set()
    for j, spec in enumerate(specs):
        at = f"{where}.follow[{j}]"
        if spec.robot not in index:
            bad.append(f"{at}.robot: unknown robot id {spec.robot}; {expected_ids(list(index))}")
            continue
        if spec.robot == rid:
            bad.append(f"{at}.robot: robot {rid} cannot follow itself")
            continue
        if spec.robot in listed:
            bad.append(f"{at}.robot: leader {spec.robot} is listed twice")
            continue
        listed.add(spec.robot)
        if spec.distance is None or spec.angle is None:
            continue
        # eqs. 3.7-3.8: the record puts the follower at distance * (cos, sin)(angle)
        # from its leader in the leader's frame, which at the start is the formation frame
        lead = slots[index[spec.robot]]
        g = math.radians(spec.angle)
        want = lead + spec.distance * np.array([math.cos(g), math.sin(g)])
        err = float(np.hypot(*(want - me)))
        if err > TOL_DISTANCE:
            d, a = offset_of(me, lead)
            bad.append(
                f"{at}: distance {spec.distance} m at angle {spec.angle} deg puts robot {rid} "
                f"{err:.3g} m from its slot; the shape wants distance {d} m, angle {a} deg"
            )
    return bad


# --------------------------------------------------------------------------- expansion
def _expand_path(robot: dict[str, Any]) -> None:
    path = robot.get("path")
    if path is not None and isinstance(path, Mapping) and "template" in path:
        pose = robot.get("pose", (0.0, 0.0, 0.0))
        robot["path"] = expand_path(path, tuple(float(v) for v in pose))


def _completed(
    raw: list[Any], rid: int, slots: np.ndarray, index: dict[int, int]
) -> list[dict[str, Any]]:
    """An explicit ``follow`` list as plain records: missing offsets derived from the slots."""
    out = []
    for rec in raw:
        rec = {"robot": rec} if not isinstance(rec, Mapping) else dict(rec)
        if rec.get("distance") is None and rec.get("angle") is None:
            rec["distance"], rec["angle"] = offset_of(slots[index[rid]], slots[index[rec["robot"]]])
        out.append(rec)
    return out


def expand_scenario(data: Mapping[str, Any], *, arrays: bool = False) -> dict[str, Any]:
    """Return a plain-model mapping: templates expanded, the input left untouched.

    With ``arrays`` the robots a template generates come as one
    :class:`~robosquad.scenario.model.RobotTable` (no Python object per robot), which
    :class:`~robosquad.scenario.model.Scenario` checks in array form; without it, as
    a list of mappings, robot by robot.

    Raises :class:`pydantic.ValidationError` of :class:`ScenarioFile` (the loader
    renders it as ``field.path: message`` lines).
    """
    parsed = ScenarioFile.model_validate(data)
    # events are not expanded (nor changed) here: they are shared, not copied
    out = {k: v if k in ("events", "robots") else copy.deepcopy(v) for k, v in data.items()}
    layout = parsed.layout
    if layout is None:
        listed = copy.deepcopy(out.get("robots"))
        if "robots" in out:
            out["robots"] = listed
        for r in listed if isinstance(listed, list) else []:
            _expand_path(r)
        return out

    gen = _generate(parsed, layout, data.get("robots") or [])
    # The model derives the shape from the follow records when there is one group
    # leader; write the slots only when they say more (given one by one, or several
    # group leaders whose relative placement the records do not fix).
    counts = np.diff(gen.ptr)
    for k, r in gen.entries.items():
        counts[k] = len(r["follow"])
    heads = int(np.count_nonzero(counts == 0))
    if layout.explicit or heads > 1:
        centred = layout.slots - layout.slots.mean(axis=0)
        out["formation"] = {
            "slots": {
                rid: [float(round(x, 9)), float(round(y, 9))]
                for rid, (x, y) in zip(layout.ids, centred, strict=True)
            }
        }
    else:
        out.pop("formation", None)
    out.pop("follow", None)
    # ids past the model's range take the list form, whose robots report them
    if arrays and max(layout.ids) <= MAX_ROBOT_ID:
        ids = np.asarray(layout.ids, dtype=np.int64)
        out["robots"] = RobotTable(ids, gen.poses, gen.ptr, ids[gen.lead], gen.dist, gen.ang,
                                   extras=gen.entries)
    else:
        out["robots"] = [gen.entries.get(k) or gen.robot(k, layout.ids)
                         for k in range(len(layout.ids))]
    return out


@dataclass(frozen=True)
class _Generated:
    """The robots a template generates: poses (N, 3), follow records in compressed
    rows (leaders as slot indices), and the robots with an entry in ``robots:`` as
    plain mappings (paths expanded), by slot."""

    poses: np.ndarray
    ptr: np.ndarray
    lead: np.ndarray
    dist: np.ndarray
    ang: np.ndarray
    entries: dict[int, dict[str, Any]]

    def robot(self, k: int, ids: list[int]) -> dict[str, Any]:
        a, b = int(self.ptr[k]), int(self.ptr[k + 1])
        return {
            "id": ids[k],
            "pose": self.poses[k].tolist(),
            "follow": [{"robot": ids[j], "distance": d, "angle": g}
                       for j, d, g in zip(self.lead[a:b].tolist(), self.dist[a:b].tolist(),
                                          self.ang[a:b].tolist(), strict=True)],
        }


def _generate(parsed: ScenarioFile, layout: Layout, raw_entries: Any) -> _Generated:
    form = parsed.formation
    assert form is not None
    index = {rid: k for k, rid in enumerate(layout.ids)}
    poses = initial_pose_array(
        layout.slots,
        form.origin,
        form.heading,
        jitter=form.jitter,
        heading_jitter=form.heading_jitter,
        seed=form.jitter_seed,
    )
    ptr, lead, dist, ang = follow_arrays(layout.slots, leader_rows(layout.leaders))
    gen = _Generated(poses, ptr, lead, dist, ang, {})
    entries = {entry.id: raw_entries[k] for k, entry in enumerate(parsed.robots or [])}
    for rid, entry in entries.items():
        k = index[rid]
        robot = gen.robot(k, layout.ids)
        for key, v in entry.items():
            if key == "follow":
                robot["follow"] = _completed(v, rid, layout.slots, index)
            elif key != "id":
                robot[key] = copy.deepcopy(v)
        _expand_path(robot)
        gen.entries[k] = robot
    return gen


def thesis_scenario(
    group: str,
    path: str,
    *,
    follow: str | Mapping[str, Any] = "nearest",
    mode: str = "speed-time",
    dt: float = 0.1,
    name: str | None = None,
    **sections: Any,
) -> dict[str, Any]:
    """A template-form scenario mapping for one of the thesis' groups on one of its paths.

    ``group`` is "A", "B" or "C" (:data:`~.templates.THESIS_GROUPS`), ``path`` is "1",
    "L" or "8" (:data:`~.paths.THESIS_PATHS`); ``follow`` a follow template name or a
    ``follow:`` section (e.g. ``{"edges": ...}``). ``steps`` is set so the run ends just
    before the leader reaches the end of its path (a stopped leader has no direction
    of motion for the metric). Extra keyword arguments are top-level sections
    (``sensing={...}``, ``communication={...}``) merged in as given.
    """
    g, p = str(group).upper(), str(path).upper()
    if g not in THESIS_GROUPS:
        raise ValueError(f"group: expected one of {', '.join(THESIS_GROUPS)}, got {group!r}")
    if p not in THESIS_PATHS:
        raise ValueError(f"path: expected one of {', '.join(THESIS_PATHS)}, got {path!r}")
    spec = dict(THESIS_PATHS[p], mode=mode)
    expanded = expand_path(spec, (0.0, 0.0, 0.0))
    steps = max(1, int(path_duration(expanded, (0.0, 0.0, 0.0)) / dt) - 10)
    data: dict[str, Any] = {
        "schema_version": 1,
        "name": name or f"group{g}_{p}",
        "simulation": {"dt": dt, "steps": steps, "seed": 0},
        "formation": dict(THESIS_GROUPS[g]),
        "follow": {"template": follow} if isinstance(follow, str) else dict(follow),
        "robots": [{"id": 0, "path": spec}],
    }
    for key, value in sections.items():
        if isinstance(value, Mapping) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return data
