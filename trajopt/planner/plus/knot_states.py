"""Improvement 1 with the dynamics in the loop: the knot states by a small nonlinear programme (IPOPT).

The conclusion (seed lines 1150-1153) asks for via-point speeds "chosen to minimise the global time of the
trajectory" with the manipulator's dynamics. :mod:`.via_speeds` searches the magnitudes K along step 1's
directions with the path's time-optimal timing as a black box. This module states the choice as a nonlinear
programme on the path's own structure and solves it with exact derivatives:

- the path is the one of :mod:`.path`: one quintic transition (eq. 3.1 with non-zero E, F) between consecutive
  knots (the via points and the rectification points), written here in real time: knot k has a speed ``v_k``
  [rad/s] and an acceleration ``a_k`` [rad/s^2] (rest at both ends), transition k a duration ``T_k`` [s];
- the variables: ``T_k``; ``a_k`` (improvement 2; zero when it is off); the magnitude ``K_k`` along step 1's
  direction ``e_k`` (``v_k = K_k e_k``, the thesis's shape constraint) or, with ``free_directions``, the whole
  vector ``v_k`` (the conclusion's "magnitude and, optionally, direction"); with ``free_positions`` (True, or
  a mask over the knots), the joint vectors of those non-via knots, displaced orthogonally to their direction
  (:func:`displacement_basis`; the via points stay where the task puts them);
- the objective: the motion time ``sum T_k``;
- the constraints, at ``samples_per_transition`` points of every transition and at every knot: the motor
  torques (the robot's inverse dynamics through the closed chain, :class:`~trajopt.core.robots.symbolic.
  SymbolicRobot`) within the limits tightened by the margin, the joint positions within their limits, the joint
  speeds under ``torque+speed``, with a deviation bound, the hand within the (tightened) bound of its MOVEL
  segment's straight line, and the hand outside every obstacle of the task (improvement 4);
- IPOPT with the exact Hessian (CasADi's algorithmic differentiation, assembled through the samples' states:
  :meth:`KnotStateProgramme._hessian`), started from the path of the speed search slowed uniformly until its
  samples keep the torque limits.

The constraints hold at the samples only: the caller times the resulting path exactly (TOPP-RA, :mod:`.timing`),
measures its deviation on dense sampling, and keeps it only if it is faster than the path it started from.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy import sparse

from ...core import budget, codegen, solver_stop
from ...core.result import ConstraintSet
from ...core.robots.symbolic import SymbolicRobot
from ...core.trajectory import Trajectory, quintic_hermite_piece
from .path import Knots

DEFAULT_SAMPLES_PER_TRANSITION = 6  # interior constraint samples per transition (the knots are samples too)
MIN_TRANSITION_S = 1e-3  # [s] lower bound of a transition's duration
ACCELERATION_SCALE_FLOOR = 1.0  # [rad/s^2] smallest scale of the acceleration variables
SPEED_SCALE_FLOOR = 0.1  # [rad/s] smallest scale of the speed variables
# IPOPT's settings (the iteration and wall-time caps come from the caller: ApPlusOptions' programme_max_*)
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "tol": 1e-6, "acceptable_tol": 1e-4,
                 "mu_strategy": "adaptive", "mumps_pivot_order": 6}
SOLVED_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
# the joint position rows keep this fraction of each joint's range from its limits: a quintic can bulge past a
# limit between samples (seen on the thesis task without a bound), and the caller checks the path exactly
POSITION_MARGIN_FRACTION = 0.01
# a fixed knot (a via point) with a joint this close to a position limit [rad] has that joint at rest there, its
# acceleration pointing inside: any other speed crosses the limit (seen on Cartesian Panda tasks whose IK ends on one)
LIMIT_CONTACT_RAD = 1e-6
# the obstacle rows keep the hand this fraction of a sphere's radius outside it at the samples (between them it may
# come closer; the caller checks the path on 1 ms samples)
OBSTACLE_MARGIN_FRACTION = 0.1


def hermite_basis(theta: np.ndarray) -> np.ndarray:
    """The quintic Hermite basis and its first two derivatives in theta, shape (3, 6, S).

    ``q(theta) = H0 q0 + T H1 v0 + T^2 H2 a0 + H3 q1 + T H4 v1 + T^2 H5 a1`` on a transition of duration T
    (the same polynomial as :func:`~trajopt.core.trajectory.quintic_hermite_piece`).
    """
    t = np.asarray(theta, dtype=float)
    p = np.stack([t ** k for k in range(6)])  # (6, S)
    c = np.array([[1, 0, 0, -10, 15, -6],
                  [0, 1, 0, -6, 8, -3],
                  [0, 0, 0.5, -1.5, 1.5, -0.5],
                  [0, 0, 0, 10, -15, 6],
                  [0, 0, 0, -4, 7, -3],
                  [0, 0, 0, 0.5, -1, 0.5]], dtype=float)
    k = np.arange(6)
    d1 = c[:, 1:] * k[1:]
    d2 = c[:, 2:] * (k[2:] * (k[2:] - 1))
    return np.stack([c @ p, d1 @ p[:5], d2 @ p[:4]])


def displacement_basis(direction: np.ndarray) -> np.ndarray:
    """An orthonormal basis (nq, nq - 1) of the joint displacements orthogonal to a knot's direction e_k.

    A rectification point moved along its own direction slides along the path: the motion time hardly changes,
    a direction in which the programme is nearly flat. With the point's whole joint vector free, IPOPT wandered
    and stopped at its iteration cap (150), and its last iterate followed the round-off (1.14-1.32 s on the
    thesis task, 3 cm, over thread counts); in this basis it converges (106-142 iterations, 1.1325-1.1331 s).
    The identity when the direction is zero.
    """
    e = np.asarray(direction, dtype=float)
    norm = float(np.linalg.norm(e))
    if norm == 0.0:
        return np.eye(len(e))
    u, _, _ = np.linalg.svd((e / norm)[:, None], full_matrices=True)
    return u[:, 1:]


@dataclass
class KnotStates:
    """The states of a path's knots.

    Speeds (K + 1, nq) [rad/s], accelerations (K + 1, nq) [rad/s^2], durations (K,) [s] and joint vectors
    (K + 1, nq) [rad].
    """

    v: np.ndarray
    a: np.ndarray
    T: np.ndarray
    q: np.ndarray

    def path(self, knots: Knots) -> Trajectory:
        """The C2 quintic trajectory through the knots with these states, in real time."""
        pieces = np.stack([quintic_hermite_piece(self.q[k], self.v[k], self.a[k], self.q[k + 1], self.v[k + 1],
                                                 self.a[k + 1], float(self.T[k])) for k in range(len(self.T))])
        breaks = np.concatenate([[0.0], np.cumsum(self.T)])
        return Trajectory(breaks, pieces, breaks[knots.is_via], continuity_order=2)


@dataclass
class KnotStateSolve:
    """What the programme did: the states, IPOPT's status and iterations, the sampled duration (sum of T) [s]."""

    states: KnotStates
    status: str
    iterations: int
    duration_s: float

    @property
    def solved(self) -> bool:
        """IPOPT converged (to its tolerance or its acceptable level)."""
        return self.status in SOLVED_STATUSES


@functools.lru_cache(maxsize=8)
def sample_function(robot, code: str) -> ca.Function:
    """(q, v, a) -> (motor torques [N m]; hand position [m]), (nq + 3,), of one sample.

    SX on CasADi's virtual machine (``code = "vm"``) or compiled with its derivatives (``"compiled"``,
    :mod:`trajopt.core.codegen`; one library per robot, whatever the task, the knots or the limits).
    """
    sym = SymbolicRobot(robot)
    q, v, a = (ca.SX.sym(x, robot.nq) for x in "qva")
    name = "knot_sample_" + "".join(c if c.isalnum() else "_" for c in robot.name)
    f = ca.Function(name, [q, v, a], [ca.vertcat(sym.inverse_dynamics(q, v, a), sym.hand_position(q))])
    if code == "compiled":
        f, _, _ = codegen.compiled(f)
    return f


class KnotStateProgramme:
    """The nonlinear programme on the knot states of a path (see the module docstring)."""

    def __init__(self, robot, knots: Knots, constraint_set: ConstraintSet, *, torque_margin: float,
                 free_directions: bool, accelerations: bool, free_positions: bool | np.ndarray = False,
                 bound_m: float | np.ndarray | None = None, via_xyz: np.ndarray | None = None,
                 movel: np.ndarray | None = None,
                 samples_per_transition: int = DEFAULT_SAMPLES_PER_TRANSITION, code: str = "auto",
                 obstacles: tuple = ()):
        self.robot, self.knots, self.cs = robot, knots, ConstraintSet(constraint_set)
        self.code = codegen.resolve_stage_code(code)
        self.free_directions, self.accelerations = bool(free_directions), bool(accelerations)
        self.n = n = robot.nq
        self.n_tr = knots.n_knots - 1
        lim = robot.limits
        self.tau_lim = np.asarray(lim.tau_max_nm, dtype=float)
        self.tau_bound = self.tau_lim * (1.0 - float(torque_margin))
        self.q_min, self.q_max = np.asarray(lim.q_lower_rad, float), np.asarray(lim.q_upper_rad, float)
        margin = POSITION_MARGIN_FRACTION * (self.q_max - self.q_min)
        self.q_lo, self.q_hi = self.q_min + margin, self.q_max - margin
        self.qd_max = np.asarray(lim.qd_max_rad_s, dtype=float)
        m = int(samples_per_transition)
        theta = np.arange(m + 1) / (m + 1)  # theta = 0 (the knot) and m interior points
        self.sample_tr = np.concatenate([np.repeat(np.arange(self.n_tr), m + 1), [self.n_tr - 1]])
        self.sample_theta = np.concatenate([np.tile(theta, self.n_tr), [1.0]])
        self.bound = bound_m
        self.obstacles = tuple(obstacles)
        # variable layout: per interior knot the speed (1 or n), the acceleration (n or 0), with free_positions a
        # rectification point's displacement orthogonal to its direction (n - 1); then the durations
        nv, na = (n if free_directions else 1), (n if accelerations else 0)
        self.cols: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.basis: dict[int, np.ndarray] = {}
        movable = np.broadcast_to(np.asarray(free_positions, dtype=bool), (knots.n_knots,))
        o = 0
        for k in knots.interior:
            nq = 0
            if movable[k] and not knots.is_via[k]:
                self.basis[int(k)] = B = displacement_basis(knots.direction[k])
                nq = B.shape[1]
            self.cols[int(k)] = (np.arange(o, o + nv), np.arange(o + nv, o + nv + na),
                                 np.arange(o + nv + na, o + nv + na + nq))
            o += nv + na + nq
        self.t_offset = o
        self.nz = o + self.n_tr
        self._build(via_xyz, movel)

    # ------------------------------------------------------------------ variables
    def pack(self, states: KnotStates) -> np.ndarray:
        """Variables (unscaled) of the states; the speed along e_k when the directions are kept."""
        z = np.empty(self.nz)
        for k, (cv, ca_, cq) in self.cols.items():
            z[cv] = states.v[k] if self.free_directions else float(states.v[k] @ self.knots.direction[k])
            z[ca_] = states.a[k][:len(ca_)]
            if len(cq):
                z[cq] = self.basis[k].T @ (states.q[k] - self.knots.q[k])
        z[self.t_offset:] = states.T
        return z

    def unpack(self, z: np.ndarray) -> KnotStates:
        """The states of unscaled variables."""
        K1 = self.knots.n_knots
        v, a, q = np.zeros((K1, self.n)), np.zeros((K1, self.n)), self.knots.q.copy()
        for k, (cv, ca_, cq) in self.cols.items():
            v[k] = z[cv] if self.free_directions else z[cv[0]] * self.knots.direction[k]
            if len(ca_):
                a[k] = z[ca_]
            if len(cq):
                q[k] = self.knots.q[k] + self.basis[k] @ z[cq]
        return KnotStates(v, a, np.asarray(z[self.t_offset:], dtype=float).copy(), q)

    def _knot_expr(self, z, k: int):
        """(q, v, a) of knot k as CasADi expressions of the variables."""
        n = self.n
        cols = self.cols.get(k)
        if cols is None:  # the rest ends
            return ca.DM(self.knots.q[k]), ca.DM.zeros(n), ca.DM.zeros(n)
        cv, ca_, cq = cols
        v = z[cv.tolist()] if self.free_directions else z[int(cv[0])] * ca.DM(self.knots.direction[k])
        a = z[ca_.tolist()] if len(ca_) else ca.DM.zeros(n)
        q = ca.DM(self.knots.q[k]) + (ca.mtimes(ca.DM(self.basis[k]), z[cq.tolist()]) if len(cq) else 0)
        return q, v, a

    # ------------------------------------------------------------------ the programme
    def _sample_states(self, z, H, dH, ddH):
        """q, q_dot, q_ddot (n, S) at the samples, as expressions of the variables z.

        The knots' states in (n, K + 1) matrices, each basis function's weights per sample in a sparse (K + 1, S)
        matrix (a sample depends on its transition's two knots only), so that the graph holds a few matrix
        products whatever the number of transitions. Before (2026-12-24), one set of products per transition:
        the same values to 2e-15, 11.1 ms against 8.4 ms per Hessian of the thesis task's moving stage, 5-12 %
        of the plan (``benchmarks/README.md``).
        """
        n, K1, S = self.n, self.knots.n_knots, len(self.sample_tr)
        knots = [self._knot_expr(z, k) for k in range(K1)]
        KQ, KV, KA = (ca.horzcat(*[kn[i] for kn in knots]) for i in range(3))  # (n, K + 1)
        s, ones = np.arange(S), np.ones(S)
        first, second = (sparse.csc_matrix((ones, (self.sample_tr + j, s)), shape=(K1, S)) for j in (0, 1))
        of_tr = ca.DM(sparse.csc_matrix((ones, (self.sample_tr, s)), shape=(self.n_tr, S)))
        T = ca.repmat(ca.mtimes(z[self.t_offset:].T, of_tr), n, 1)  # each sample's duration, (n, S)
        powers = {-2: lambda x: x / T ** 2, -1: lambda x: x / T, 0: lambda x: x, 1: lambda x: x * T,
                  2: lambda x: x * T ** 2}
        out = []
        for B, shift in ((H, 0), (dH, -1), (ddH, -2)):  # d^r/dt^r of T^p H(t / T) carries T^(p - r)
            terms = []
            for p, (X, i) in enumerate(((KQ, 0), (KV, 1), (KA, 2))):  # weights of knot k (H_i) and k + 1 (H_i+3)
                weights = sparse.csc_matrix(first.multiply(B[i][None, :]) + second.multiply(B[i + 3][None, :]))
                weights.eliminate_zeros()  # a basis function that is 0 at a sample is no entry (fewer Jacobian ones)
                terms.append(powers[p + shift](ca.mtimes(X, ca.DM(weights))))
            out.append(terms[0] + terms[1] + terms[2])
        return tuple(out)

    def _build(self, via_xyz, movel) -> None:
        """The constraints g(z) = G(P(z)): P the samples' states (the quintics), G every row from the states.

        Kept apart for the Hessian of the Lagrangian (:meth:`_hessian`). The rows of G at a sample depend on that
        sample's states only, so the Hessian of lam' G is block diagonal in the states.
        """
        z = ca.MX.sym("z", self.nz)
        S, n = len(self.sample_tr), self.n
        H, dH, ddH = hermite_basis(self.sample_theta)  # (6, S)
        states = ca.vertcat(*(ca.vec(x) for x in self._sample_states(z, H, dH, ddH)))  # (3 n S,): q, q_dot, q_ddot
        w = ca.MX.sym("w", 3 * n * S)
        Q, V, A = (ca.reshape(w[i * n * S:(i + 1) * n * S], n, S) for i in range(3))
        out = sample_function(self.robot, self.code).map(S)(Q, V, A)  # (n + 3, S)
        tau, hand_xyz = out[:n, :], out[n:, :]
        self._position_rows = slice(n * S, 2 * n * S)
        g = [ca.vec(tau / ca.repmat(ca.DM(self.tau_lim), 1, S)), ca.vec(Q)]
        lbg = [np.tile(-self.tau_bound / self.tau_lim, S), np.tile(self.q_lo, S)]
        ubg = [np.tile(self.tau_bound / self.tau_lim, S), np.tile(self.q_hi, S)]
        if self.cs is ConstraintSet.TORQUE_SPEED:
            g.append(ca.vec(V / ca.repmat(ca.DM(self.qd_max), 1, S)))
            lbg.append(-np.ones(n * S))
            ubg.append(np.ones(n * S))
        if self.bound is not None:
            seg = self.knots.segment[self.sample_tr]
            dev = np.flatnonzero(np.asarray(movel, dtype=bool)[seg])
            if dev.size:
                P = hand_xyz[:, dev.tolist()]  # (3, s)
                a = np.asarray(via_xyz, float)[seg[dev]].T
                d = np.asarray(via_xyz, float)[seg[dev] + 1].T - a
                L2 = np.maximum(np.sum(d * d, axis=0), 1e-300)
                lam = ca.fmin(ca.fmax(ca.sum1((P - a) * ca.DM(d)) / ca.DM(L2).T, 0.0), 1.0)
                r = P - (ca.DM(a) + ca.repmat(lam, 3, 1) * ca.DM(d))
                seg_bound = np.broadcast_to(np.asarray(self.bound, dtype=float), (len(movel),))[seg[dev]]
                g.append(ca.sum1(r * r).T / ca.DM(seg_bound ** 2))
                lbg.append(np.full(dev.size, -np.inf))
                ubg.append(np.ones(dev.size))
        for ob in self.obstacles:  # the hand outside every sphere (inflated by the margin) at every sample
            c = ca.repmat(ca.DM(np.asarray(ob.center_m, dtype=float)), 1, S)
            r = ob.radius_m * (1.0 + OBSTACLE_MARGIN_FRACTION)
            g.append(ca.sum1((hand_xyz - c) ** 2).T / r ** 2)
            lbg.append(np.ones(S))
            ubg.append(np.full(S, np.inf))
        g_w = ca.vertcat(*g)
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        lam_rows = ca.MX.sym("lam", g_w.numel())
        hess_w, grad_w = ca.hessian(ca.dot(lam_rows, g_w), w)
        mu = ca.MX.sym("mu", states.numel())
        self._states = ca.Function("knot_sample_states", [z], [states])
        self._rows = ca.Function("knot_rows", [w], [g_w])
        self._rows_hessian = ca.Function("knot_rows_hessian", [w, lam_rows], [hess_w, grad_w])
        self._states_jacobian = ca.Function("knot_states_jacobian", [z], [ca.jacobian(states, z)])
        self._states_hessian = ca.Function("knot_states_hessian", [z, mu], [ca.hessian(ca.dot(mu, states), z)[0]])
        self._z = z
        self._g = self._rows(self._states(z))
        self._constraints = ca.Function("knot_constraints", [z], [self._g])

    def _hessian(self, y, scale: np.ndarray) -> ca.Function:
        """IPOPT's Hessian of the Lagrangian in the scaled variables y (z = scale * y), upper triangle.

        With g = G(P(z)) and the objective linear: J' H_w J + sum_j mu_j Hess P_j, where J = dP/dz, H_w the Hessian
        of lam' G in the states (block diagonal, one block per sample) and mu its gradient there. The same matrix
        as CasADi's own Hessian of lam' g to round-off, with the same sparsity (tested); that one, by
        forward-over-reverse sweeps through the quintics and the samples' dynamics together, took 14-19 ms per
        call on the thesis task's programmes at 3 cm against 6.7-8.3 ms for this one, and made each ``nlpsol``
        0.15 s to build instead of 0.04 s (``benchmarks/README.md``).
        """
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self._lbg.size)
        z = y * ca.DM(scale)
        P = self._states(z)
        hess_w, grad_w = self._rows_hessian(P, lam_g)
        J = self._states_jacobian(z)
        hz = ca.mtimes(J.T, ca.mtimes(hess_w, J)) + self._states_hessian(z, grad_w)
        D = ca.diag(ca.DM(scale))
        hy = ca.triu(ca.mtimes(D, ca.mtimes(hz, D)))
        return ca.Function("nlp_hess_l", [y, ca.MX.sym("p", 0), lam_f, lam_g], [hy], ["x", "p", "lam_f", "lam_g"],
                           ["triu_hess_gamma_x_x"])

    def violation(self, states: KnotStates) -> float:
        """Largest violation of the programme's constraints by the states (in their scaled units)."""
        g = np.asarray(self._constraints(self.pack(states))).ravel()
        return float(max(0.0, np.max(self._lbg - g), np.max(g - self._ubg)))

    def feasible_scaling(self, states: KnotStates) -> KnotStates:
        """The states slowed uniformly (v c, a c^2, T / c) by the largest c <= 1 meeting the torque and speed rows.

        Along a fixed path the torque at a sample is g + c^2 w, w the torque less gravity at c = 1: c has a closed
        form. The position and deviation rows do not depend on c.
        """
        pos, vel, acc = self.sample_states(states)
        grav, w = self.robot.inverse_dynamics_split_batch(pos, vel, acc)
        room = np.maximum(self.tau_bound - np.sign(w) * grav, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            c2 = float(np.min(np.where(np.abs(w) > 0, room / np.abs(w), np.inf)))
            if self.cs is ConstraintSet.TORQUE_SPEED:
                c2 = min(c2, float(np.min(np.where(np.abs(vel) > 0, (self.qd_max / np.abs(vel)) ** 2, np.inf))))
        c = float(np.sqrt(np.clip(c2, 1e-6, 1.0)))
        return KnotStates(states.v * c, states.a * c * c, states.T / c, states.q)

    def sample_states(self, states: KnotStates) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q_dot, q_ddot (S, n) of the states at the programme's samples (numerically)."""
        path = states.path(self.knots)
        t = path.breakpoints_s[self.sample_tr] + self.sample_theta * states.T[self.sample_tr]
        return path.q(t), path.qd(t), path.evaluate(t, 2)

    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of the unscaled variables: none, but at the joint limits.

        At a fixed knot with a joint on a position limit (within ``LIMIT_CONTACT_RAD``), that joint's speed is zero
        and its acceleration points inside (with the directions kept, the knot's magnitude is zero when its
        direction moves that joint).
        """
        lbx, ubx = np.full(self.nz, -np.inf), np.full(self.nz, np.inf)
        for k, (cv, ca_, cq) in self.cols.items():
            if len(cq):
                continue  # a moving knot leaves the limit if it must
            q = self.knots.q[k]
            at_hi, at_lo = self.q_max - q <= LIMIT_CONTACT_RAD, q - self.q_min <= LIMIT_CONTACT_RAD
            for i in np.flatnonzero(at_hi | at_lo):
                if self.free_directions:
                    lbx[cv[i]] = ubx[cv[i]] = 0.0
                elif self.knots.direction[k][i] != 0.0:
                    lbx[cv[0]] = ubx[cv[0]] = 0.0
                if len(ca_):
                    if at_hi[i]:
                        ubx[ca_[i]] = 0.0
                    else:
                        lbx[ca_[i]] = 0.0
        return lbx, ubx

    def position_row_bounds(self, start: KnotStates) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds [rad], (S, n), of the joint position rows at the samples, for a solve from ``start``.

        The limits less the margin band (``POSITION_MARGIN_FRACTION`` of the range), except where the start's own
        sample lies inside the band but within the limits (a via point near its limit, and the path leaving it):
        there the row reaches the start's position, so the rows hold at the start. A start sample past a limit gets
        the band: the rows used to widen to the limit itself there, and a start whose real-time quintics swing past
        a limit (``panda-joint-0001``: 52 deg past joint 4's, between via points 22-55 deg inside it) then let every
        converged path touch the limit at its samples and cross it between them (by 0.002-0.4 deg at 12 and 24
        samples per transition), so that step 6 kept nothing.
        """
        S = len(self.sample_tr)
        pos0 = self.sample_states(start)[0]  # (S, n)
        lo, hi = np.tile(self.q_lo, (S, 1)), np.tile(self.q_hi, (S, 1))
        inside = (pos0 >= self.q_min) & (pos0 <= self.q_max)
        lo = np.where(inside, np.minimum(lo, pos0), lo)
        hi = np.where(inside, np.maximum(hi, pos0), hi)
        return lo, hi

    def fixed_knot_samples(self) -> np.ndarray:
        """(S,) True at the samples that are a knot this programme does not move (their position rows are constant)."""
        at_knot = np.concatenate([self.sample_theta[:-1] == 0.0, [True]])
        knot = np.where(at_knot, self.sample_tr + (np.arange(len(self.sample_tr)) == len(self.sample_tr) - 1), -1)
        moving = {k for k, (_cv, _ca, cq) in self.cols.items() if len(cq)}
        return at_knot & ~np.isin(knot, list(moving))

    def solve(self, start: KnotStates, ipopt_options: dict | None = None,
              tighten_rad: tuple[np.ndarray, np.ndarray] | None = None) -> KnotStateSolve:
        """IPOPT from ``start`` (slowed first by :meth:`feasible_scaling`), variables scaled by the start's.

        ``tighten_rad``: (lower, upper), each (transitions, n) [rad], by which the position rows of every sample in
        a transition are moved inside (the lower bound up, the upper one down), except at the knots it does not move
        (a repair after a path that crossed a limit between its samples).
        """
        start = self.feasible_scaling(start)
        z0 = self.pack(start)
        lbg, ubg = self._lbg.copy(), self._ubg.copy()
        lo, hi = self.position_row_bounds(start)
        if tighten_rad is not None:
            keep = self.fixed_knot_samples()[:, None]
            lo = np.where(keep, lo, np.minimum(lo + np.asarray(tighten_rad[0])[self.sample_tr], self.q_max))
            hi = np.where(keep, hi, np.maximum(hi - np.asarray(tighten_rad[1])[self.sample_tr], self.q_min))
        lbg[self._position_rows], ubg[self._position_rows] = lo.ravel(), hi.ravel()
        scale = np.ones(self.nz)
        for cv, ca_, _ in self.cols.values():
            scale[cv] = max(SPEED_SCALE_FLOOR, float(np.max(np.abs(z0[cv]))))
            if len(ca_):
                scale[ca_] = max(ACCELERATION_SCALE_FLOOR, float(np.max(np.abs(z0[ca_]))))
        scale[self.t_offset:] = max(float(np.mean(z0[self.t_offset:])), MIN_TRANSITION_S)
        y = ca.MX.sym("y", self.nz)
        zy = y * ca.DM(scale)
        g = ca.substitute([self._g], [self._z], [zy])[0]
        f = ca.sum1(zy[self.t_offset:])
        opts: dict = dict(IPOPT_OPTIONS) | dict(ipopt_options or {})
        remaining = budget.remaining_s()  # a suite job's budget (trajopt.core.budget) caps the wall time too
        if remaining is not None:
            opts["max_wall_time"] = min(float(opts.get("max_wall_time", remaining)), remaining)
        nlp: dict = {"x": y, "f": f, "g": g}
        nlp_options: dict = {"ipopt": opts, "print_time": False, "error_on_fail": False}
        nlp_options["hess_lag"] = self._hessian(y, scale)
        nlp_options |= solver_stop.stop_options("knot_states", self.nz, g.numel())  # SIGINT / SIGTERM stop it
        solver = ca.nlpsol("knot_states", "ipopt", nlp, nlp_options)
        lbx, ubx = self.variable_bounds()
        lbx[self.t_offset:] = MIN_TRANSITION_S
        out = solver(x0=np.clip(z0, lbx, ubx) / scale, lbx=lbx / scale, ubx=ubx / scale, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        solver_stop.raise_if_interrupted("ap_plus step 6 (the knot-state programme)")
        z = np.asarray(out["x"]).ravel() * scale
        st = self.unpack(z)
        return KnotStateSolve(st, str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0)),
                              float(np.sum(st.T)))


def states_on(knots: Knots, trajectory: Trajectory, times_s: np.ndarray) -> KnotStates:
    """The knots' speeds and accelerations on a trajectory passing them at ``times_s`` (a start)."""
    v = trajectory.qd(times_s)
    a = trajectory.evaluate(times_s, 2)
    v[[0, -1]] = 0.0
    a[[0, -1]] = 0.0
    return KnotStates(v, a, np.diff(times_s), knots.q.copy())


def path_states(knots: Knots, path: Trajectory, timed: Trajectory, times_s: np.ndarray,
                grid: np.ndarray) -> KnotStates:
    """The knots' states on ``path`` itself, in its nominal time (a start on the path's own geometry).

    ``timed`` is ``path`` timed on ``grid`` (its breakpoints are the grid's points: :func:`.timing.reconstruct`),
    passing the knots at ``times_s``, which are among its breakpoints. The states are the path's speeds and
    accelerations at the knots' nominal times, the durations the nominal ones: the quintics through them are
    ``path``'s pieces (split at any knot added inside a piece), but for the first and last transitions, whose rest
    ends have zero acceleration in the programme (the path's end accelerations are not zero). The start keeps the
    path's geometry, and :meth:`KnotStateProgramme.solve` slows it uniformly until its samples keep the torque
    limits.

    :func:`states_on` (the other start) takes the timed trajectory's states at the knots: the transitions keep the
    timing's durations, but its quintics in real time are not the path and can swing far from it (52 deg past a
    joint limit on ``panda-joint-0001``, whose path keeps it).
    """
    b = timed.breakpoints_s
    if len(b) != len(grid):
        raise ValueError(f"the timed trajectory has {len(b)} breakpoints, its grid {len(grid)} points")
    idx = np.searchsorted(b, times_s)
    idx = np.clip(idx, 0, len(b) - 1)
    if not np.allclose(b[idx], times_s, rtol=0.0, atol=1e-12):
        raise ValueError("the knots' times are not breakpoints of the timed trajectory")
    sigma = grid[idx]
    v, a = path.qd(sigma), path.evaluate(sigma, 2)
    v[[0, -1]] = 0.0
    a[[0, -1]] = 0.0
    return KnotStates(v, a, np.diff(sigma), knots.q.copy())
