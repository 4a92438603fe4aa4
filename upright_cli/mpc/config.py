"""Controller configuration: YAML validated into a typed, frozen object.

The package ships the paper's values in ``upright_cli/data/controller.yaml``; a user file
given with ``--config`` overrides any subset of its keys. Unknown or ill-typed keys are errors.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from .. import inputs
from ..errors import FileError, parse_yaml
from ..vocabulary import DEFAULT_SOLVER, Mode, Strict


class ConfigError(FileError):
    """A controller configuration file is malformed."""


#: Bounds of the configuration's numbers (docs/design.md §Input files). Weights beyond
#: MAX_WEIGHT make the QP's conditioning, not the controller, decide the result.
MAX_WEIGHT = 1e9
MAX_NODES = 200
MAX_HORIZON = 20.0  # [s]
MAX_TRACKING_SATURATION = 100.0  # [m]: past any goal a run accepts, so no knee beyond it means anything
#: The QP solvers upright knows (the registry of ``mpc/solvers/``). The default, auto, is
#: daqp on the condensed QP where there are no contact-force variables, piqp on the sparse QP
#: where there are (docs/design.md §Condensed QP and the active-set solver).
SOLVERS = ("piqp", "piqp-ldlt", "piqp-multistage", "daqp", "auto", "clarabel", "proxqp", "osqp")

Weight = Annotated[float, Field(ge=0, le=MAX_WEIGHT)]
PositiveWeight = Annotated[float, Field(gt=0, le=MAX_WEIGHT)]


class Weights(Strict):
    """Cost weights (each a multiple of the identity of its block)."""

    ee_position: Weight = 1.0
    joint_position: Weight = 0.0
    joint_velocity: Weight = 0.1
    joint_acceleration: Weight = 0.01
    jerk: PositiveWeight = 0.001
    force: PositiveWeight = 0.001


class Slack(Strict):
    """How the QP is softened so that it stays feasible from any measured state
    (``docs/design.md`` §Slack model).

    equalities: the balancing rows the contact forces cannot meet (with frictionless contacts:
        the tangential gravito-inertial acceleration) — ``exact``: ``|T h| ≤ s`` with the
        balancing slack, which stays zero while they can hold; ``soft``: a least-squares penalty
        ``quadratic/2 ‖T h‖²`` (the authors' model), so a small residual buys progress and the
        objects' real friction absorbs it. Rows the forces can always meet stay hard in both.
    grouping: ``node`` — one slack per node shared by all its softened balancing rows (friction
        pyramids or wrench-cone facets, and the exact force-free rows); ``row`` — one per row.
        Collision rows have their own slack per node either way.
    linear, quadratic: penalty ``linear s + quadratic s²/2`` of every slack; ``quadratic`` also
        weighs the least-squares balancing rows.
    contact_scaling: scale each object's residual by 1/(m sqrt(n_c)) (n_c its contact points).
    initial_balance: weight of the balancing residual at the measured node 0 (fixed state).
    """

    equalities: Literal["exact", "soft"] = "soft"
    grouping: Literal["node", "row"] = "node"
    quadratic: PositiveWeight = 100.0
    linear: Weight = 100.0
    contact_scaling: bool = True
    initial_balance: PositiveWeight = 100.0


class ProjectileConfig(Strict):
    """How thrown balls are estimated and avoided (``docs/design.md`` §Obstacles and projectiles).

    constraint: ``nodes`` — every robot sphere against the ball's predicted centre at each node's
        time; ``path`` — the balanced objects' sphere against the nearest point of the ball's
        whole predicted flight (the authors' formulation).
    process_noise: q of the Kalman filter: white-acceleration spectral density [m²/s³]
        (``acceleration``) or per-step variance rate, covariance h² q I (``per_step``)
    process_model: ``acceleration`` or ``per_step`` (the authors' form)
    measurement_std: the filter's measurement noise [m] (None: the scenario's true noise)
    gravity_above: apply gravity in the filter only above this height [m] (None: always)
    nis_gate: drop measurements whose normalised innovation squared exceeds this (None: keep all)
    measure_velocity: also measure the velocity as the difference of consecutive positions (the
        authors' measurement model)
    """

    constraint: Literal["nodes", "path"] = "nodes"
    process_noise: float = Field(0.1, gt=0, le=1e6)
    process_model: Literal["acceleration", "per_step"] = "acceleration"
    measurement_std: float | None = Field(None, gt=0, le=1.0)
    gravity_above: float | None = Field(None, ge=-100, le=100)
    nis_gate: float | None = Field(None, gt=0, le=1e6)
    measure_velocity: bool = False


class ControllerConfig(Strict):
    """horizon T [s], dt [s], constraint mode, QP solver, weights, slack penalties.

    min_tray_height: lowest allowed height of the tray's top surface above the ground [m]
    (a soft constraint like the collision distances; None: no ground).
    self_collision: keep the balanced objects' collision sphere clear of the arm and base
    (the robot file's ``self_collision`` pairs; soft, like the obstacle distances).
    tracking_saturation: knee L [m] of the EE tracking cost's Huber function: beyond L from the
    goal the cost grows linearly and pulls as it does at L (None: quadratic everywhere, the
    paper's cost; docs/design.md §Far goals and the step of an update).
    line_search: each policy update halves its SQP step until the L1 merit does not increase
    (false: the full step, the plain real-time iteration; "far": from the first update at which the
    EE is farther from its goal than ``tracking_saturation`` on, which for the paper's goals is
    never, so their runs keep the plain iteration and its cost). The balancing rows are quadratic in
    the joint velocities, so a large step leaves their linearisation: with a far goal full steps
    break balancing (docs/design.md §Far goals and the step of an update).
    balancing: how full/robust balancing enters the QP — ``forces`` (contact-force variables,
    as in the paper), ``cone`` (forces eliminated through the contacts' wrench cones; for
    contacts that form a tree, every object on one chain of supports: docs/design.md DR6) or
    ``auto`` (cone where possible).
    """

    horizon: float = Field(2.0, gt=0, le=MAX_HORIZON)
    dt: float = Field(0.1, ge=0.001, le=1.0)
    mode: Mode = "robust"
    solver: Literal[SOLVERS] = DEFAULT_SOLVER
    balancing: Literal["auto", "forces", "cone"] = "auto"
    weights: Weights = Weights()
    tracking_saturation: float | None = Field(2.25, gt=0, le=MAX_TRACKING_SATURATION)
    line_search: bool | Literal["far"] = "far"
    slack: Slack = Slack()
    qp_tolerance: float = Field(1e-7, ge=1e-12, le=1e-2)
    min_tray_height: float | None = Field(0.05, ge=-1.0, le=3.0)
    self_collision: bool = True
    projectile: ProjectileConfig = ProjectileConfig()

    @model_validator(mode="after")
    def _whole_nodes(self):
        n = self.horizon / self.dt
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(f"horizon {self.horizon} is not a whole number of dt {self.dt}")
        if round(n) > MAX_NODES:
            raise ValueError(f"horizon / dt = {round(n)} nodes; at most {MAX_NODES}")
        return self

    @property
    def n_nodes(self) -> int:
        """N, the number of intervals (N + 1 nodes)."""
        return int(round(self.horizon / self.dt))


def _default_dict() -> dict:
    text = resources.files("upright_cli").joinpath("data/controller.yaml").read_text()
    return parse_yaml(text)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


#: A controller configuration file as the input loader sees it (upright_cli/inputs.py): the
#: user's file is a subset of the keys, merged over the defaults before it is validated.
KIND = inputs.Kind(ControllerConfig, ConfigError, {}, "of configuration keys", empty_ok=True)


def load_config(path: str | Path | None = None, **overrides) -> ControllerConfig:
    """The shipped defaults, overridden by the YAML file at ``path`` and then by ``overrides``
    (top-level keys whose value is not None, e.g. ``mode="full"`` from a CLI option)."""
    data = _default_dict()
    source = "default controller configuration"
    if path is not None:
        source = str(path)
        data = _merge(data, inputs.read_document(KIND, path)[1])
    data = _merge(data, {k: v for k, v in overrides.items() if v is not None})
    return inputs.validate(KIND, data, source)
