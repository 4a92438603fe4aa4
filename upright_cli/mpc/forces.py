"""A plan's contact forces (docs/design.md DR1, §Logs): the plan's own force variables where its
MPC has them, else the forces closest to balancing its planned motion with the real friction —
what ``upright plan --plot`` draws and the logs' ``/mpc/forces`` carries."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..balancing import KinematicState
from ..feasibility import fit_forces
from ..vocabulary import GRAVITY_W
from .model import split_state


class PlanForces(NamedTuple):
    """The contact forces at a plan's nodes (:func:`plan_forces`).

    source: ``planned`` (the plan's own force variables) or ``recovered`` (fitted to its motion)
    layout: the :class:`~upright_cli.contacts.ContactForceLayout` xi is laid out in
    contacts: the contacts its points belong to (``layout.contact`` indexes them: the
        arrangement's, or its CoM-box corner copies', :func:`~upright_cli.balancing.com_corners`)
    xi: forces, shape (nodes, n_xi) [N]
    residual: ``min ‖GI − F xi‖`` over forces in the real friction pyramids, per node [N and N m
        mixed, as the rows of GI]; unbalanced: residual above 1e-4 of the objects' weight (bool)
    ee: the EE kinematics at the nodes (no derivatives)
    """

    source: str
    layout: object
    contacts: tuple
    xi: np.ndarray
    residual: np.ndarray
    unbalanced: np.ndarray
    ee: object

    @property
    def normal_N(self) -> np.ndarray:
        """Normal force at each point, shape (nodes, P) [N]."""
        return np.einsum("npi,pi->np", self.layout.forces_e(self.xi), self.layout.basis[:, :, 0])

    @property
    def tangential_N(self) -> np.ndarray:
        """Tangential force at each point along its (t1, t2), shape (nodes, P, 2) [N]."""
        return np.einsum("npi,pij->npj", self.layout.forces_e(self.xi), self.layout.basis[:, :, 1:])


def plan_forces(mpc, plan, nodes=slice(None)) -> PlanForces:
    """The contact forces at a plan's nodes (all, or ``nodes``): the plan's own force variables
    when its MPC has them (``planned``), else the forces that come closest to balancing each
    node's planned motion with the objects' real friction (mu - mu_margin, the ``full`` model;
    ``recovered``), by the least-squares force fit (:func:`~upright_cli.feasibility.fit_forces`).
    Either way ``residual`` is that fit's, so a node no real forces balance is ``unbalanced``."""
    ee = mpc.robot.ee_kinematics(*split_state(plan.X[nodes]), derivatives=False)
    kin = KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)
    real = mpc.problem.real_balancing
    # least squares: an exact feasibility test would fail on a solver-tolerance residual
    fit = fit_forces(real.F, real.D, real.gravito_inertial(kin), exact=False)
    weight = float(real.mass.sum()) * abs(GRAVITY_W[2])
    unbalanced = ~(fit.residual <= 1e-4 * weight)  # inf (the QP failed) counts as unbalanced
    if mpc.problem.forces:  # robust's are frictionless, soft rows and all
        return PlanForces("planned", mpc.bc.layout, mpc.bc.arrangement.contacts, np.asarray(plan.XI[nodes], float),
                          fit.residual, unbalanced, ee)
    return PlanForces("recovered", real.layout, real.arrangement.contacts, fit.xi, fit.residual, unbalanced, ee)
