"""Balancing constraints: Newton–Euler equations of every object and friction pyramids (docs/design.md §Balancing).

For object o (mass m, CoM c and inertia I about the CoM, both in the tray frame e) and the EE
kinematic state (C_we, omega_e, alpha_e, a_e), the gravito-inertial wrench is

    GI_o = [ m (a_e + alpha × c + omega × (omega × c) - C_weᵀ g) ]
           [ I alpha + omega × (I omega)                         ]

and the contact wrench is linear in the force vector xi with constant coefficients, so the
equality rows are the residual ``h = GI(kin) - F xi`` (6 rows per object); the forces' layout
and F are in :mod:`upright_cli.contacts`.

Inequalities are written as values that must be ≥ 0: for each frictional contact the inner
pyramid ``mu f_n ∓ f_t1 ∓ f_t2 ≥ 0`` (4 rows, which imply f_n ≥ 0), for a frictionless one
``f_n ≥ 0``. They are linear in xi with the constant matrix ``D``.

Everything is vectorised over a leading axis of N nodes; the constant matrices are built once.

Rotation Jacobians are with respect to a right (body-frame) perturbation
``C_we ← C_we Exp(dtheta)``, the convention of pinocchio's LOCAL frame Jacobians.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np

from .arrangement import Arrangement
from .contacts import ContactForceLayout, contact_wrench_matrix, force_layout, pyramid_matrix
from .errors import UprightError
from .feasibility import fit_forces
from .vocabulary import GRAVITY_W, MODES, Mode, skew

class KinematicState(NamedTuple):
    """EE kinematic state at N nodes, everything expressed in e.

    C_we: EE orientation, shape (N, 3, 3)
    omega_e: angular velocity, shape (N, 3) [rad/s]
    alpha_e: angular acceleration, shape (N, 3) [rad/s²]
    a_e: classical linear acceleration of the EE origin, shape (N, 3) [m/s²]
    """

    C_we: np.ndarray
    omega_e: np.ndarray
    alpha_e: np.ndarray
    a_e: np.ndarray

    @classmethod
    def at_rest(cls, C_we: np.ndarray) -> KinematicState:
        """Still EE with orientation(s) C_we, shape (3, 3) or (N, 3, 3)."""
        C = np.asarray(C_we, float).reshape(-1, 3, 3)
        z = np.zeros((len(C), 3))
        return cls(C, z, z.copy(), z.copy())


class KinematicJacobians(NamedTuple):
    """Derivatives of constraint rows (N, rows) with respect to each kinematic quantity.

    Each is shape (N, rows, 3); ``theta`` is the right perturbation of C_we.
    """

    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    a: np.ndarray


def _per_object(I: np.ndarray, v: np.ndarray) -> np.ndarray:
    """I_o v_n (N, n_obj, 3) for every object's matrix I (n_obj, 3, 3) and node's vector v (N, 3)
    (one batched product, then the axes put in node, object order)."""
    return np.swapaxes(I @ v.T, 0, 2).swapaxes(1, 2)


@dataclass(frozen=True)
class BalancingConstraints:
    """The balancing constraints of one arrangement in one mode; one subclass per family of
    modes (:class:`NoBalancing`, :class:`UpwardTray`, :class:`AlignedTray`,
    :class:`ContactForces`), built by :func:`balancing_constraints`.

    mass: shape (n_obj,) [kg]; com_e: shape (n_obj, 3) [m]; inertia_e: shape (n_obj, 3, 3)
    F: contact wrench matrix, shape (n_eq, n_xi) (only for force modes)
    D: inequality matrix, shape (n_ineq, n_xi)
    """

    mode: str
    arrangement: Arrangement
    layout: ContactForceLayout
    mass: np.ndarray
    com_e: np.ndarray
    inertia_e: np.ndarray
    F: np.ndarray
    D: np.ndarray

    #: Whether the family has contact-force variables.
    has_forces: ClassVar[bool] = False

    @property
    def n_xi(self) -> int:
        return self.layout.n_xi

    @property
    def n_eq(self) -> int:
        return 0

    @property
    def n_ineq(self) -> int:
        return 0

    def gravito_inertial(self, kin: KinematicState) -> np.ndarray:
        """GI(kin), shape (N, 6 n_obj): the left-hand side of every object's Newton–Euler rows."""
        m, c, I = self.mass, self.com_e, self.inertia_e
        w, al = kin.omega_e, kin.alpha_e
        g_e = kin.C_we[:, 2, :] * GRAVITY_W[2]  # C_weᵀ g with g along world z
        Sw = skew(w)
        M = skew(al) + Sw @ Sw  # alpha × c + omega × (omega × c) = M c
        a_o = kin.a_e[:, None, :] + np.swapaxes(M @ c.T, 1, 2)  # (N, n_obj, 3)
        newton = m[None, :, None] * (a_o - g_e[:, None, :])
        Iw = _per_object(I, w)
        euler = _per_object(I, al) + np.swapaxes(Sw @ np.swapaxes(Iw, 1, 2), 1, 2)
        return np.concatenate([newton, euler], axis=2).reshape(len(w), -1)

    def _zeros(self, kin: KinematicState, rows: int) -> KinematicJacobians:
        z = np.zeros((len(kin.C_we), rows, 3))
        return KinematicJacobians(z, z, z, z)

    def equality(self, kin: KinematicState, xi: np.ndarray | None = None) -> np.ndarray:
        """Residual of the equality rows, shape (N, n_eq); zero when balanced."""
        return np.zeros((len(kin.C_we), 0))

    def equality_jacobians(self, kin: KinematicState) -> KinematicJacobians:
        """d(equality)/d(kinematics), each shape (N, n_eq, 3)."""
        return self._zeros(kin, 0)

    def equality_force_jacobian(self) -> np.ndarray:
        """d(equality)/d(xi), shape (n_eq, n_xi), the same at every node."""
        return np.zeros((self.n_eq, self.n_xi))

    def inequality(self, kin: KinematicState, xi: np.ndarray | None = None) -> np.ndarray:
        """Inequality rows, shape (N, n_ineq); each must be ≥ 0."""
        return np.zeros((len(kin.C_we), 0))

    def inequality_jacobians(self, kin: KinematicState) -> KinematicJacobians:
        """d(inequality)/d(kinematics), each shape (N, n_ineq, 3)."""
        return self._zeros(kin, self.n_ineq)

    def inequality_force_jacobian(self) -> np.ndarray:
        """d(inequality)/d(xi), shape (n_ineq, n_xi)."""
        return np.zeros((self.n_ineq, self.n_xi))

    # ---- helpers -------------------------------------------------------------------------

    def static_forces(self, kin: KinematicState) -> np.ndarray | None:
        """Smallest-norm forces satisfying every equality and inequality at each node, shape
        (N, n_xi), or None when some node admits none (the objects cannot stay balanced);
        :func:`~upright_cli.feasibility.fit_forces`, exact."""
        if self.n_xi == 0:  # a mode without force variables: none to find
            return np.zeros((len(kin.C_we), 0))
        fit = fit_forces(self.F, self.D, self.gravito_inertial(kin), exact=True)
        return fit.xi if fit.found.all() else None

    def balance_residual(self, kin: KinematicState) -> np.ndarray:
        """How far each node is from balanced: ``min over admissible xi of ‖GI(kin) - F xi‖``
        (xi in the friction pyramids), shape (N,) [N and N m mixed, as the rows of GI].
        Zero exactly when forces exist that balance every object; independent of how a
        controller represents the constraints (:func:`~upright_cli.feasibility.fit_forces`,
        least squares)."""
        if self.n_xi == 0:  # no force variables (a mode without them): nothing offsets GI
            return np.linalg.norm(self.gravito_inertial(kin), axis=1)
        return fit_forces(self.F, self.D, self.gravito_inertial(kin), exact=False).residual


class NoBalancing(BalancingConstraints):
    """``none``: no balancing rows."""


class UpwardTray(BalancingConstraints):
    """``upward``: the tray normal vertical, ``(C_weᵀ e_z)_xy = 0`` (two rows)."""

    @property
    def n_eq(self) -> int:
        return 2

    def equality(self, kin, xi=None):
        return kin.C_we[:, 2, :2].copy()  # x, y of C_weᵀ e_z

    def equality_jacobians(self, kin):
        z_e = kin.C_we[:, 2, :]  # C_weᵀ e_z; perturbed: z_e + z_e × dtheta
        z = np.zeros((len(kin.C_we), 2, 3))
        return KinematicJacobians(skew(z_e)[:, :2], z, z.copy(), z.copy())


class AlignedTray(BalancingConstraints):
    """``aligned``: the tray normal along the gravito-inertial acceleration at the EE, ``(a_e −
    g_e)_xy = 0`` (two rows), the tray pushing up, ``(a_e − g_e)_z ≥ 0`` (one)."""

    @property
    def n_eq(self) -> int:
        return 2

    @property
    def n_ineq(self) -> int:
        return 1

    @staticmethod
    def _specific_force(kin):
        return kin.a_e - np.einsum("nji,j->ni", kin.C_we, GRAVITY_W)

    def _jacobians(self, kin, rows: slice) -> KinematicJacobians:
        N = len(kin.C_we)
        g_e = np.einsum("nji,j->ni", kin.C_we, GRAVITY_W)
        z = np.zeros((N, rows.stop - rows.start, 3))
        return KinematicJacobians(-skew(g_e)[:, rows], z, z.copy(), np.broadcast_to(np.eye(3)[rows], z.shape).copy())

    def equality(self, kin, xi=None):
        return self._specific_force(kin)[:, :2]

    def equality_jacobians(self, kin):
        return self._jacobians(kin, slice(0, 2))

    def inequality(self, kin, xi=None):
        return self._specific_force(kin)[:, 2:]  # the tray pushes up along its normal

    def inequality_jacobians(self, kin):
        return self._jacobians(kin, slice(2, 3))


class ContactForces(BalancingConstraints):
    """``full`` and ``robust``: every object's Newton–Euler rows ``GI(x) − F xi = 0`` (6 per
    object) and the friction pyramids ``D xi ≥ 0`` on the contact forces."""

    has_forces: ClassVar[bool] = True

    @property
    def n_eq(self) -> int:
        return 6 * len(self.mass)

    @property
    def n_ineq(self) -> int:
        return self.D.shape[0]

    def equality(self, kin, xi=None):
        return self.gravito_inertial(kin) - np.atleast_2d(xi) @ self.F.T

    def equality_jacobians(self, kin):
        """The force Jacobian is ``-F`` (constant; see :meth:`equality_force_jacobian`).

        Per object (mass m, CoM c, inertia I) the Newton rows are ``m (a + [alpha]× c + [omega]×² c − g_e)``
        and the Euler rows ``I alpha + omega × I omega``, so (right perturbation theta of C_we,
        g_e = C_weᵀ g): d/dtheta = [−m [g_e]×; 0] (``g_e(theta) ≈ g_e + g_e × theta``),
        d/domega = [m (omega cᵀ + (omegaᵀc) I − 2 c omegaᵀ); [omega]× I − [I omega]×],
        d/dalpha = [−m [c]×; I], d/da = [m I; 0]. The alpha and a blocks are constant."""
        N = len(kin.C_we)
        m, c, I = self.mass, self.com_e, self.inertia_e
        n_obj = len(m)
        w = kin.omega_e
        g_e = kin.C_we[:, 2, :] * GRAVITY_W[2]
        mm = m[None, :, None, None]
        Jth = np.zeros((N, n_obj, 6, 3))
        Jth[:, :, :3] = -mm * skew(g_e)[:, None]
        Jw = np.empty((N, n_obj, 6, 3))
        wc = w @ c.T  # (N, n_obj): omegaᵀ c
        Jw[:, :, :3] = mm * (w[:, None, :, None] * c[None, :, None, :] + wc[..., None, None] * np.eye(3)
                             - 2 * c[None, :, :, None] * w[:, None, None, :])
        Iw = _per_object(I, w)
        Jw[:, :, 3:] = skew(w)[:, None] @ I[None] - skew(Iw)
        Jal, Ja = self._constant_jacobians(N)
        return KinematicJacobians(*(j.reshape(N, 6 * n_obj, 3) for j in (Jth, Jw, Jal, Ja)))

    def _constant_jacobians(self, N: int) -> tuple[np.ndarray, np.ndarray]:
        """d/dalpha, d/da at N nodes, (N, n_obj, 6, 3) each (read-only views of one node's)."""
        Jal, Ja = self._node_constant_jacobians
        return np.broadcast_to(Jal, (N,) + Jal.shape), np.broadcast_to(Ja, (N,) + Ja.shape)

    @cached_property
    def _node_constant_jacobians(self) -> tuple[np.ndarray, np.ndarray]:
        m, c, I = self.mass, self.com_e, self.inertia_e
        Jal = np.zeros((len(m), 6, 3))
        Jal[:, :3] = -m[:, None, None] * skew(c)
        Jal[:, 3:] = I
        Ja = np.zeros((len(m), 6, 3))
        Ja[:, :3] = m[:, None, None] * np.eye(3)
        return Jal, Ja

    def equality_force_jacobian(self):
        return -self.F

    def inequality(self, kin, xi=None):
        return np.atleast_2d(xi) @ self.D.T

    def inequality_force_jacobian(self):
        return self.D


#: The class of each mode.
FAMILIES: dict[str, type[BalancingConstraints]] = {"none": NoBalancing, "upward": UpwardTray, "aligned": AlignedTray,
                                                   "full": ContactForces, "robust": ContactForces}


def mode_mu(arr: Arrangement, mode: str, mu_min=None) -> list[float]:
    """The friction coefficient each contact uses in ``mode``: mu - mu_margin in ``full``, the
    minimum statically-feasible value in ``robust`` (computed when ``mu_min`` is None)."""
    if mode == "full":
        return [c.mu - c.mu_margin for c in arr.contacts]
    if mode == "robust":
        if mu_min is None:
            from .friction import minimum_friction

            mu_min = minimum_friction(arr).mu_per_contact
        return list(mu_min)
    return [0.0 for _ in arr.contacts]


def com_corners(arr: Arrangement) -> Arrangement:
    """``arr`` with every object that has a CoM box (``com_box``) replaced by eight copies, one
    per corner of the box: the same shape, mass, inertia about its CoM and contact with the tray,
    its CoM moved to the corner; named ``<object>@<corner>``, the corner as signs, e.g. ``box@+-+``
    (docs/design.md §CoM-robust balancing). Balancing every copy is balancing the object with its
    CoM at each corner. ``arr`` itself when no object has a box."""
    import dataclasses
    from itertools import product

    if all(b.com_box is None for b in arr.bodies):
        return arr
    bodies, names = [], {}
    for b in arr.bodies:
        if b.com_box is None:
            bodies.append(b)
            continue
        names[b.name] = []
        for signs in product((1.0, -1.0), repeat=3):
            tag = "".join("+" if x > 0 else "-" for x in signs)
            shift_e = b.C_eo @ (np.array(signs) * b.com_box)
            copy = dataclasses.replace(b, name=f"{b.name}@{tag}", com_e=b.com_e + shift_e, com_box=None)
            bodies.append(copy)
            names[b.name].append(copy.name)
    contacts = []
    for c in arr.contacts:
        boxed = [n for n in c.pair if n in names]
        if not boxed:
            contacts.append(c)
            continue
        (n,) = boxed  # a boxed object touches the tray alone (the arrangement's rule)
        contacts += [dataclasses.replace(c, first=copy if c.first == n else c.first,
                                         second=copy if c.second == n else c.second) for copy in names[n]]
    return dataclasses.replace(arr, bodies=tuple(bodies), contacts=tuple(contacts))


def unmovable_com_boxes(arr: Arrangement, bc: BalancingConstraints) -> list[str]:
    """The objects of ``arr`` whose CoM box, as ``bc`` balances it, forbids moving the tray along
    itself (docs/design.md §CoM-robust balancing): a box with height (hz > 0) whose corner copies
    are frictionless (robust mode where the minimum friction is 0). Frictionless, each corner c
    needs its tangential gravito-inertial acceleration a_t + [α × c + ω × (ω × c)]_t to vanish;
    two corners a height d apart along the normal n differ in it by d (α × n) + O(ω²), so α must
    stay along n: the tray can never start tilting, and a level tray at rest then never
    accelerates in its plane. Every horizontal motion violates these rows."""
    if not bc.has_forces:
        return []
    contacts = bc.arrangement.contacts
    frictionless = {n for ci in set(bc.layout.contact[bc.layout.mu == 0].tolist()) for n in contacts[ci].pair}
    return [b.name for b in arr.bodies if b.com_box is not None and b.com_box[2] > 0
            and any(n.startswith(b.name + "@") for n in frictionless)]


def com_box_warnings(arr: Arrangement, bc: BalancingConstraints) -> list[str]:
    """One warning per object of :func:`unmovable_com_boxes`, saying what to do instead."""
    return [f"object '{n}': in {bc.mode} mode its CoM box's corners are frictionless and at different heights, "
            "which no motion along the tray can balance (the tray may never start tilting): expect the balancing "
            "rows violated and the goal missed; use full mode, whose corners have the planning mu "
            "(docs/design.md §CoM-robust balancing)" for n in unmovable_com_boxes(arr, bc)]


def balancing_constraints(arr: Arrangement, mode: str, mu_min=None) -> BalancingConstraints:
    """Build the constraints of ``arr`` in ``mode`` (one of :data:`MODES`).

    ``full`` uses mu - mu_margin; ``robust`` the minimum statically-feasible mu per contact
    (scalar forces where it is 0). Both use the inset contact points. In these two, objects with
    a CoM box are balanced at each of its corners (:func:`com_corners`); ``mu_min`` is then per
    contact of the corner copies.
    """
    if mode not in MODES:
        raise UprightError(f"unknown constraint mode '{mode}' (choose from {', '.join(MODES)})")
    family = FAMILIES[mode]
    force_mode = family.has_forces
    if force_mode:
        arr = com_corners(arr)
    # modes without forces get an empty layout (zip over no coefficients)
    layout = force_layout(arr, mode_mu(arr, mode, mu_min) if force_mode else [], inset=True)
    bodies = arr.balanced_bodies
    mass = np.array([b.mass for b in bodies])
    com = np.array([b.com_e for b in bodies]).reshape(-1, 3)
    inertia = np.array([b.inertia_e for b in bodies]).reshape(-1, 3, 3)
    F = contact_wrench_matrix(arr, layout) if force_mode else np.zeros((0, 0))
    D = pyramid_matrix(layout) if force_mode else np.zeros((0, 0))
    return family(mode, arr, layout, mass, com, inertia, F, D)


__all__ = [
    "KinematicState", "KinematicJacobians", "BalancingConstraints", "NoBalancing", "UpwardTray", "AlignedTray",
    "ContactForces", "FAMILIES",
    "balancing_constraints", "com_box_warnings", "residual_scale", "unmovable_com_boxes",
    "split_equalities",
]


def _coupled_row_groups(bc: BalancingConstraints) -> list[np.ndarray]:
    """Equality-row indices of each group of balanced objects coupled by shared contacts."""
    names = [b.name for b in bc.arrangement.balanced_bodies]
    parent = {n: n for n in names}

    def root(n: str) -> str:
        while parent[n] != n:
            n = parent[n]
        return n

    for c in bc.arrangement.contacts:
        if c.first in parent and c.second in parent:
            parent[root(c.first)] = root(c.second)
    groups: dict[str, list[int]] = {}
    for i, n in enumerate(names):
        groups.setdefault(root(n), []).extend(range(6 * i, 6 * i + 6))
    return [np.array(v) for v in groups.values()]


class EqualitySplit(NamedTuple):
    """Constant row transforms of the equality rows ``h`` (each shape (rows, n_eq)).

    forces: rows the forces can always meet (their force Jacobian has full row rank)
    kinematic: force-free rows with a nonzero first-order dependence on (a_e, alpha_e, g_e)
    centripetal: force-free rows that vanish whenever omega_e = 0 (quadratic in omega_e)
    """

    forces: np.ndarray
    kinematic: np.ndarray
    centripetal: np.ndarray


def residual_scale(bc: BalancingConstraints) -> np.ndarray:
    """Per-row scale of the balancing residual, shape (n_eq,) [1/kg]: 1 / (m_o sqrt(n_o)) on the
    six rows of object o, with n_o the number of contact points that touch it.

    Dividing by the mass turns each row into an acceleration (or, for torques, acceleration
    times length), so a penalty weighs a 1 kg box and a 0.02 kg die alike; dividing by sqrt(n_o)
    keeps an object's penalty from growing with the number of points its support is cut into
    (the authors' scaling, ``docs/design.md`` §Slack model).
    """
    names = [b.name for b in bc.arrangement.balanced_bodies]
    n = np.zeros(len(names))
    for p in range(len(bc.layout.dim)):
        c = bc.arrangement.contacts[bc.layout.contact[p]]
        for name in (c.first, c.second):
            if name in names:
                n[names.index(name)] += 1
    return np.repeat(1.0 / (bc.mass * np.sqrt(np.maximum(n, 1.0))), 6)


def split_equalities(bc: BalancingConstraints, samples: int = 64, seed: int = 0, scale=None) -> EqualitySplit:
    """Split the equality rows ``h = GI(kin) - F xi = 0`` into independent groups.

    scale: optional per-row weights (n_eq,), e.g. :func:`residual_scale`; the split is then that
    of the scaled rows ``diag(scale) h`` and every transform applies to the unscaled h, so
    ``‖T h‖`` measures the scaled residual (the rows it describes are the same either way).

    ``Q_Fᵀ h`` (Q_F an orthonormal basis of range F) can always be met by the forces. The rest,
    ``Q_⊥ᵀ h = Q_⊥ᵀ GI(kin)``, constrains the kinematics alone — with frictionless contacts the
    gravito-inertial acceleration at every CoM must be normal to its support — and for several
    objects these rows repeat one another (seven cups state the same condition seven times).
    GI is linear in a fixed set of kinematic features (a_e, alpha_e, g_e and the products
    omega_i omega_j), so the span of ``Q_⊥ᵀ GI`` over random states is its span over all states;
    an orthonormal basis of it removes the repetition.

    Among those force-free rows, some vanish whenever omega_e = 0: e.g. for CoMs c that span a
    plane, requiring ``(a_e + alpha × c + omega × (omega × c) - g_e)_xy`` to be the same at every
    c forces ``omega_y² + omega_z² = omega_x² + omega_z² = omega_x omega_y = 0`` — exactly
    frictionless multi-object balancing only allows a tray that never rotates. Such rows have a
    zero gradient at their solution, so the MPC treats them as a least-squares penalty (the
    friction they stand for is tiny: |omega|² |c| / g); they are returned separately.
    ``forces h = kinematic h = centripetal h = 0`` together are equivalent to ``h = 0``.
    """
    n_eq = bc.F.shape[0]
    w = np.ones(n_eq) if scale is None else np.asarray(scale, float)
    F = w[:, None] * bc.F
    # Work per group of objects coupled by shared contacts, so T_f stays block-sparse (and is
    # the identity where a group's forces already have full row rank, as in full mode).
    Q_F, Q_perp = [], []
    for rows in _coupled_row_groups(bc):
        Fg = F[rows][:, np.any(F[rows] != 0, axis=0)]
        Ug, sv, _ = np.linalg.svd(Fg, full_matrices=True)
        rank = int(np.sum(sv > 1e-9 * max(sv.max(initial=0.0), 1.0)))
        embed = np.zeros((n_eq, len(rows)))
        embed[rows, np.arange(len(rows))] = 1.0
        if rank == len(rows):
            Q_F.append(embed)
            continue
        Q_F.append(embed @ Ug[:, :rank])
        Q_perp.append(embed @ Ug[:, rank:])
    Q_F = np.hstack(Q_F)
    Q_perp = np.hstack(Q_perp) if Q_perp else np.zeros((n_eq, 0))
    empty = np.zeros((0, n_eq))
    if Q_perp.shape[1] == 0:
        return EqualitySplit(Q_F.T * w, empty, empty)
    rng = np.random.default_rng(seed)
    from scipy.spatial.transform import Rotation

    def sample(rotating: bool) -> KinematicState:
        w = rng.normal(size=(samples, 3)) if rotating else np.zeros((samples, 3))
        return KinematicState(Rotation.random(samples, random_state=rng).as_matrix(), w,
                              rng.normal(size=(samples, 3)), rng.normal(size=(samples, 3)))

    def basis(Y):
        u, s_, _ = np.linalg.svd(Y, full_matrices=True)
        r = int(np.sum(s_ > 1e-9 * max(s_.max(initial=0.0), 1.0)))
        return u[:, :r], u[:, r:]

    span, _ = basis(Q_perp.T @ (w * bc.gravito_inertial(sample(True))).T)
    T = (Q_perp @ span).T  # independent force-free rows
    lin, quad = basis(T @ (w * bc.gravito_inertial(sample(False))).T)
    return EqualitySplit(Q_F.T * w, lin.T @ T * w, quad.T @ T * w)


class WrenchConeFacets(NamedTuple):
    """The contact wrench cone of an arrangement: balanced exactly when some z has
    ``H GI + Z z ≤ 0`` (docs/design.md DR1, DR6).

    H: facets on the object wrenches, shape (n_facets, n_eq)
    Z: facets on the loop wrenches z, shape (n_facets, n_loop) (n_loop = 0 for a tree of contacts)
    Z_xi: the loop wrenches of contact forces, ``z = Z_xi xi``, shape (n_loop, n_xi)
    """

    H: np.ndarray
    Z: np.ndarray
    Z_xi: np.ndarray

    @property
    def n_loop(self) -> int:
        return self.Z.shape[1]


def contact_wrench_cone(bc: BalancingConstraints) -> WrenchConeFacets:
    """Facets of the arrangement's contact wrench cone: ``H GI + Z z ≤ 0`` holds for some loop
    wrench z exactly when forces exist in the friction cones with ``F xi`` equal to GI along
    range F (docs/design.md DR1, DR6).

    The contacts are grouped into *edges* of a graph whose nodes are the balanced objects and
    the ground (the tray and the fixtures, one node): an edge is every contact between two of
    them. Each edge e carries a wrench W_e, the one its forces put on its *child* (the end
    farther from the ground), in the cone spanned by the child's rows of F applied to the
    pyramids' edge rays (the normals, for frictionless points); qhull finds each edge's facets
    H_e in the span B_e of its generators, W_e = B_e y_e. The object wrenches are a constant
    linear map of the edge wrenches, GI = M y. When the graph is a tree (every object rests on
    one chain of supports down to the ground: single objects, stacks, dice), M is injective, so
    ``y = M⁺ GI`` and the facets are ``blockdiag(H_e) M⁺``: no variables at all. For objects
    that touch only the ground, M is block diagonal and this is each object's own cone. Each
    loop of the graph (the arch's top block on two pillars) adds wrenches no equation fixes —
    the null space of M, orthonormal basis N: ``y = M⁺ GI + N z`` with z the *loop wrenches*,
    kept as variables (6 per loop with friction), and ``Z = blockdiag(H_e) N``. Every object
    reaches the ground through its contacts (an arrangement lists one with each object's parent).
    """
    from scipy.linalg import block_diag, null_space
    from scipy.spatial import ConvexHull, QhullError

    arr, lay, F = bc.arrangement, bc.layout, bc.F
    balanced = [b.name for b in arr.balanced_bodies]
    edges = _contact_edges(arr, lay.contact, balanced)
    blocks, columns = [], []
    for (child, pair), points in edges.items():
        rows = slice(6 * balanced.index(child), 6 * balanced.index(child) + 6)
        cols = np.concatenate([np.arange(lay.index[p], lay.index[p] + lay.dim[p]) for p in points])
        gens = []
        for p in points:
            i, d, mu = lay.index[p], lay.dim[p], lay.mu[p]
            rays = [[1.0]] if d == 1 else [[1, mu, 0], [1, -mu, 0], [1, 0, mu], [1, 0, -mu]]
            gens += [F[rows, i : i + d] @ np.array(r) for r in rays]
        G = np.array(gens)
        U, sv, _ = np.linalg.svd(G.T)
        r = int(np.sum(sv > 1e-9 * sv.max()))
        basis = U[:, :r]  # span of the edge's wrenches on its child, (6, r)
        Gr = G @ basis / np.linalg.norm(G, axis=1, keepdims=True)
        try:
            eq = ConvexHull(np.vstack([np.zeros(r), Gr])).equations
        except QhullError as exc:
            raise UprightError(f"contact {list(pair)} of '{child}': its wrench cone could not be computed ({exc})") from None
        facets = eq[np.abs(eq[:, -1]) < 1e-9, :-1]
        blocks.append(np.unique(np.round(facets / np.linalg.norm(facets, axis=1, keepdims=True), 10), axis=0))
        # what a child wrench B_e y does to every object: B_e y to the child, the same forces as its
        # support sees them to the other end (nothing to the ground)
        col = F[:, cols] @ np.linalg.pinv(F[rows, cols]) @ basis
        col[rows] = basis
        # the edge's coordinates of contact forces: y_e = B_eᵀ (the child's rows of F xi)
        Y = np.zeros((r, bc.n_xi))
        Y[:, cols] = basis.T @ F[rows, cols]
        columns.append((rows, basis, col, Y))
    if len(edges) == len(balanced) and all(pair[0] == "" for _, pair in edges):  # on the ground alone: DR1's cones
        H = np.vstack([_on_rows(b @ basis.T, rows, F.shape[0]) for b, (rows, basis, *_) in zip(blocks, columns)])
        return WrenchConeFacets(H, np.zeros((len(H), 0)), np.zeros((0, bc.n_xi)))
    M = np.hstack([c[2] for c in columns])
    N = null_space(M, rcond=1e-9)  # the loop wrenches' directions, (Σ r_e, n_loop)
    Hb = block_diag(*blocks)
    Z = Hb @ N
    Z[np.abs(Z) < 1e-14] = 0.0
    Z_xi = N.T @ np.vstack([c[3] for c in columns])
    return WrenchConeFacets(Hb @ np.linalg.pinv(M, rcond=1e-9), Z, Z_xi)


def formulation_of(arr: Arrangement, mode: str) -> dict:
    """How ``balancing: auto`` puts an arrangement's ``mode`` (full or robust) into the QP, as
    ``upright inspect`` reports it: ``cone`` with its facet rows and loop-wrench variables per
    node (none for a tree of contacts), or ``forces`` with their count and why."""
    bc = balancing_constraints(arr, mode)
    try:
        cone = contact_wrench_cone(bc)
    except UprightError as exc:  # qhull failed on an edge's generators
        return {"formulation": "forces", "facet_rows": 0, "loop_variables": 0, "force_variables": bc.n_xi,
                "why": str(exc)}
    return {"formulation": "cone", "facet_rows": len(cone.H), "loop_variables": cone.n_loop, "force_variables": 0,
            "why": None}


def _on_rows(H: np.ndarray, rows: slice, n: int) -> np.ndarray:
    """H (k, 6) placed on the object rows ``rows`` of a (k, n) matrix."""
    out = np.zeros((len(H), n))
    out[:, rows] = H
    return out


def _contact_edges(arr: Arrangement, contact_of_point: np.ndarray, balanced: list[str]) -> dict:
    """The contact graph's edges, {(child, (node, node)): its contact points (indices of the force
    layout's points)}: contacts grouped by the pair of nodes they join (the ground — every body
    not in ``balanced`` — as the node ""), each edge's child its end farther from the ground
    (breadth first from it; where both ends are as far, in a loop, either: the loop's wrenches
    are variables whichever end the edge's are written on)."""
    def node(name: str) -> str:
        return name if name in balanced else ""

    by_pair: dict[tuple[str, str], list[int]] = {}
    for p, ci in enumerate(contact_of_point):
        a, b = sorted(node(n) for n in arr.contacts[int(ci)].pair)
        if a != b:  # a contact between two fixtures (or the tray and a fixture) carries nothing of ours
            by_pair.setdefault((a, b), []).append(p)
    depth, frontier = {"": 0}, [""]
    while frontier:
        nxt = []
        for n in frontier:
            for a, b in by_pair:
                for x, y in ((a, b), (b, a)):
                    if x == n and y not in depth:
                        depth[y] = depth[n] + 1
                        nxt.append(y)
        frontier = nxt
    far = lambda n: depth.get(n, len(balanced) + 1)  # noqa: E731  (unreachable: farthest)
    return {(max(pair, key=far), pair): pts for pair, pts in by_pair.items()}
