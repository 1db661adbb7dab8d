"""The one robot type: a Pinocchio tree, its motor coupling, its limits, its hand frame and an IK solver.

Every arm (the IRB-6 with its parallelogram, a URDF arm) is an :class:`Arm`; it owns the ``pin.Model`` and its
``pin.Data`` and implements :class:`~trajopt.core.robots.base.SerialRobot`. Planning coordinates ``q`` are
[rad] for revolute and [m] for prismatic joints; torques are motor torques [N m] (forces [N] on a prismatic
joint) through the coupling (:mod:`.coupling`; identity for an open chain).

Batched calls evaluate all samples in one call: inverse dynamics by ``pinocchio.rneaInParallel`` over a pool
of model/data copies, hand positions by numpy forward kinematics (:mod:`.joints`).
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError, check_vector, fmt_values
from ..option_types import describe_value
from .base import JointLimits
from .coupling import MotorCoupling
from .ik import IkSolver, NumericalIK
from .joints import REVOLUTE, frame_positions_batch, joint_axes

# Threads of pinocchio.rneaInParallel: one by default, since sweeps and suites run methods in parallel processes
# and more threads per process oversubscribe the cores (measured: 2 threads on a loaded 2-core machine are slower).
DEFAULT_BATCH_THREADS = 1
MAX_BATCH_THREADS = 64  # pin.ModelPool holds one Data per thread; more threads than cores only add contention


class Arm:
    """A serial arm on one Pinocchio model (see the module docstring).

    Attributes:
        name: robot name (``irb6``, ``ur5``, ``panda``, or the URDF's robot name).
        nq: number of planning coordinates.
        joint_names: name of each planning coordinate.
        joint_kinds: ``"revolute"`` or ``"prismatic"`` for each planning coordinate.
        motor_names: name of each motor.
        limits: joint position, speed, acceleration and motor torque limits (may be replaced by a copy).
        listing_point_zero_rad: the vector the planner's listing variant reads as a Cartesian "point 0".
        model: the ``pin.Model`` (tree; gravity set explicitly).
        data: its ``pin.Data``.
        end_effector: name of the hand frame in the model.
        hand_frame_id: its frame id.
        coupling: the motor coupling (identity for an open chain).
        ik_solver: the inverse-kinematics solver (:class:`~trajopt.core.robots.ik.NumericalIK` by default).
        description: one line saying what the arm is (first line of :meth:`summary`).
        batch_threads: threads of the batched inverse dynamics (``pinocchio.rneaInParallel``).
    """

    def __init__(self, model: pin.Model, *, name: str, end_effector: str, limits: JointLimits,
                 coupling: MotorCoupling | None = None, joint_names: tuple[str, ...] | None = None,
                 joint_kinds: tuple[str, ...] | None = None, listing_point_zero_rad=None,
                 ik_solver: IkSolver | None = None, description: str = ""):
        self.model = model
        self.data = model.createData()
        self.name = str(name)
        self._joints = joint_axes(model)
        if model.nq != model.nv or model.nq != len(self._joints):
            raise InvalidInputError(f"{name}: model has nq = {model.nq}, nv = {model.nv} for {len(self._joints)} "
                                    "joints; every joint must have one coordinate")
        self.coupling = MotorCoupling.identity(model.nq) if coupling is None else coupling
        if self.coupling.n_tree != model.nq:
            raise InvalidInputError(f"{name}: the coupling maps {self.coupling.n_tree} tree coordinates, the model "
                                    f"has {model.nq}")
        self.nq = self.coupling.n
        identity = self.coupling.is_identity
        if joint_names is None:
            joint_names = tuple(j.name for j in self._joints) if identity else tuple(f"q{i + 1}" for i in
                                                                                     range(self.nq))
        if joint_kinds is None:
            joint_kinds = tuple(j.kind for j in self._joints) if identity else (REVOLUTE,) * self.nq
        if len(joint_names) != self.nq or len(joint_kinds) != self.nq:
            raise InvalidInputError(f"{name}: {len(joint_names)} joint names and {len(joint_kinds)} kinds for "
                                    f"{self.nq} planning coordinates")
        self.joint_names, self.joint_kinds = tuple(joint_names), tuple(joint_kinds)
        self.motor_names = self.coupling.motor_names or self.joint_names
        if limits.n != self.nq:
            raise InvalidInputError(f"{name}: limits for {limits.n} joints, the arm has {self.nq}")
        self.limits = limits
        if not isinstance(end_effector, str) or not model.existFrame(end_effector):
            frames = [f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)]
            raise InvalidInputError(f"{name}: no frame {end_effector!r} for the end effector; frames: "
                                    f"{', '.join(frames)}")
        self.end_effector = str(end_effector)
        self.hand_frame_id = int(model.getFrameId(end_effector))
        self.listing_point_zero_rad = (np.array(limits.q_upper_rad, dtype=float) if listing_point_zero_rad is None
                                       else check_vector(f"{name}: listing_point_zero_rad", listing_point_zero_rad,
                                                         self.nq))
        self.ik_solver: IkSolver = NumericalIK() if ik_solver is None else ik_solver
        self.description = description or f"{name} ({self.nq} joints)"
        self._batch_threads = DEFAULT_BATCH_THREADS
        # the batched calls' pin.ModelPool (its Data), one per thread: the model is shared read-only, the Data are
        # not, so a thread drawing figures (reproduce) never writes into the Data another thread reads. A guard:
        # pin 4.1's rneaInParallel keeps the GIL (one shared pool gave bit-identical torques from two threads)
        self._pools = threading.local()

    @property
    def batch_threads(self) -> int:
        """Threads of the batched inverse dynamics (``pinocchio.rneaInParallel``), in [1, MAX_BATCH_THREADS]."""
        return self._batch_threads

    @batch_threads.setter
    def batch_threads(self, value: int) -> None:
        integral = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
        n = int(value) if integral else 0
        if not 1 <= n <= MAX_BATCH_THREADS:  # 100,000 pools of Data crashed the process (SIGSEGV)
            raise InvalidInputError(f"{self.name}: batch_threads must be an integer in [1, {MAX_BATCH_THREADS}], got "
                                    f"{describe_value(value)}")
        self._batch_threads = n

    def __getstate__(self) -> dict:
        """The state to pickle: all but the per-thread pools and the ``pin.Data``, which loading rebuilds.

        A robot can so be sent to a worker process; its ``pin.Model`` round-trips bit-exactly.
        """
        state = dict(self.__dict__)
        del state["_pools"], state["data"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.data = self.model.createData()
        self._pools = threading.local()

    # ------------------------------------------------------------------ coordinates
    @property
    def gravity_m_s2(self) -> float:
        """Magnitude of the model's gravity [m/s^2]."""
        return float(np.linalg.norm(self.model.gravity.linear))

    @property
    def tree_from_q(self) -> np.ndarray:
        """(nt, nq) map from planning to tree coordinates (identity for an open chain)."""
        return self.coupling.tree_from_q

    @property
    def tree_offset(self) -> np.ndarray:
        """(nt,) offset of the tree coordinates [rad] or [m]."""
        return self.coupling.tree_offset

    @property
    def motor_torque_from_tree(self) -> np.ndarray:
        """(nq, nt) map from the tree's generalized forces to motor torques."""
        return self.coupling.motor_torque_from_tree

    @property
    def motor_from_q(self) -> np.ndarray:
        """(nq, nq) map from planning to motor coordinates."""
        return self.coupling.motor_from_q

    @property
    def motor_offset(self) -> np.ndarray:
        """(nq,) offset of the motor coordinates [rad] or [m]."""
        return self.coupling.motor_offset

    def tree_state(self, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tree coordinates and their rates from planning coordinates."""
        n = self.nq
        return self._tree_state(check_vector("q", q, n), check_vector("v", v, n), check_vector("a", a, n))

    def _tree_state(self, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        C = self.coupling.tree_from_q
        return C @ q + self.coupling.tree_offset, C @ v, C @ a

    def motor_angles(self, q) -> np.ndarray:
        """Motor coordinates u [rad] or [m] at q."""
        return self.coupling.motor_from_q @ check_vector("q", q, self.nq) + self.coupling.motor_offset

    def _check_batch(self, name: str, X) -> np.ndarray:
        """``X`` as a finite (N, nq) float array, or InvalidInputError naming the first bad sample."""
        try:
            if np.iscomplexobj(X):  # numpy would drop the imaginary part with only a warning
                raise TypeError("complex")
            X = np.atleast_2d(np.asarray(X, dtype=float))
        except (TypeError, ValueError):
            raise InvalidInputError(f"{self.name}: {name} must be numbers of shape (N, {self.nq}), got "
                                    f"{type(X).__name__}") from None
        if X.ndim != 2 or X.shape[1] != self.nq:
            raise InvalidInputError(f"{self.name}: {name} must have shape (N, {self.nq}), got {X.shape}")
        if not np.isfinite(X).all():
            k = int(np.flatnonzero(~np.isfinite(X).all(axis=1))[0])
            raise InvalidInputError(f"{self.name}: {name} sample {k + 1} is not finite ({fmt_values(X[k])})")
        return X

    def _tree_batch(self, Q, V=None, A=None, *, configurations_only: bool = False):
        C = self.coupling.tree_from_q.T
        Qt = self._check_batch("Q", Q) @ C + self.coupling.tree_offset
        if configurations_only:
            return Qt
        if V is None or A is None:
            raise InvalidInputError(f"{self.name}: give the speeds V and the accelerations A, each (N, {self.nq}), "
                                    "with the configurations Q")
        V, A = self._check_batch("V", V), self._check_batch("A", A)
        if not V.shape == A.shape == (Qt.shape[0], self.nq):
            raise InvalidInputError(f"{self.name}: Q, V, A of shapes {Qt.shape[0]}, {V.shape}, {A.shape} rows")
        return Qt, V @ C, A @ C

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Motor torques [N m], shape (nq,), at q, v [rad/s], a [rad/s^2] (planning coordinates)."""
        n = self.nq
        q, v, a = check_vector("q", q, n), check_vector("v", v, n), check_vector("a", a, n)
        qt, vt, at = self._tree_state(q, v, a)
        return self.coupling.motor_torque_from_tree @ pin.rnea(self.model, self.data, qt, vt, at)

    def gravity_torque(self, q) -> np.ndarray:
        """Gravity part G(q) of the motor torques [N m], shape (nq,)."""
        q = check_vector("q", q, self.nq)
        qt = self.coupling.tree_from_q @ q + self.coupling.tree_offset
        return self.coupling.motor_torque_from_tree @ pin.computeGeneralizedGravity(self.model, self.data, qt)

    def inverse_dynamics_split(self, q, v, a) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques as (G(q), M(q) a + C(q, v) v) [N m] (annex B.3, eq. B.1)."""
        tau_g = self.gravity_torque(q)
        return tau_g, self.inverse_dynamics(q, v, a) - tau_g

    def _rnea_batch(self, Qt: np.ndarray, Vt: np.ndarray, At: np.ndarray) -> np.ndarray:
        """Tree generalized forces for stacked tree states (N, nt) in one call of pinocchio.rneaInParallel."""
        if Qt.shape[0] == 0:
            return np.zeros((0, self.model.nv))
        threads = self._batch_threads
        pool = getattr(self._pools, "pool", None)
        if pool is None or self._pools.size != threads:
            pool = self._pools.pool = pin.ModelPool(self.model, threads)
            self._pools.size = threads
        # (N, nt) row-major is (nt, N) column-major: the layout Pinocchio expects, no copy.
        tau = pin.rneaInParallel(threads, pool, Qt.T, Vt.T, At.T)
        return np.asarray(tau).reshape(self.model.nv, Qt.shape[0]).T  # a single sample comes back as a vector

    def inverse_dynamics_batch(self, Q, V, A) -> np.ndarray:
        """Motor torques [N m] for stacked states (N, nq) -> (N, nq), all samples in one call."""
        Qt, Vt, At = self._tree_batch(Q, V, A)
        return self._rnea_batch(Qt, Vt, At) @ self.coupling.motor_torque_from_tree.T

    def gravity_torque_batch(self, Q) -> np.ndarray:
        """Gravity motor torques [N m] for stacked configurations (N, nq) -> (N, nq)."""
        Qt = self._tree_batch(Q, configurations_only=True)
        zero = np.zeros_like(Qt)
        return self._rnea_batch(Qt, zero, zero) @ self.coupling.motor_torque_from_tree.T

    def inverse_dynamics_split_batch(self, Q, V, A) -> tuple[np.ndarray, np.ndarray]:
        """Motor torques split as (G(q), M(q) a + C(q, v) v) [N m] for stacked states (N, nq), each (N, nq).

        One call of ``rneaInParallel`` on the 2N tree states (the N samples, then the same configurations at
        rest): the same numbers as :meth:`gravity_torque_batch` and :meth:`inverse_dynamics_batch` less it, at
        one call's cost.
        """
        return self.inverse_dynamics_split_blocks(Q, V, A, [self._check_batch("Q", Q).shape[0]])[0]

    def inverse_dynamics_split_blocks(self, Q, V, A, sizes) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`inverse_dynamics_split_batch` of consecutive blocks of the stacked states, in one RNEA call.

        ``sizes``: the blocks' sample counts (summing to N). Each block's (G, rest) is mapped to the motors on its
        own, so it holds the numbers of :meth:`inverse_dynamics_split_batch` on that block alone (the row count of a
        matrix product can change its rounding).
        """
        Qt, Vt, At = self._tree_batch(Q, V, A)
        n = Qt.shape[0]
        try:
            sizes = [int(x) for x in sizes]
        except (TypeError, ValueError):
            raise InvalidInputError(f"{self.name}: block sizes must be sample counts, got {sizes!r:.60}") from None
        if sum(sizes) != n or min(sizes, default=0) < 0:
            raise InvalidInputError(f"{self.name}: block sizes {sizes} do not split {n} samples")
        zero = np.zeros_like(Vt)
        both = self._rnea_batch(np.concatenate([Qt, Qt]), np.concatenate([Vt, zero]), np.concatenate([At, zero]))
        to_motor = self.coupling.motor_torque_from_tree.T
        out, start = [], 0
        for size in sizes:
            gravity = both[n + start:n + start + size] @ to_motor
            out.append((gravity, both[start:start + size] @ to_motor - gravity))
            start += size
        return out

    def path_torque_coefficients_batch(self, Q, dQ, ddQ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(m, c, g) [N m] of the motor torques tau = m s_ddot + c s_dot^2 + g along a path, each (N, nq).

        At path states (q, q', q'') (N, nq): g = ID(q, 0, 0), m = ID(q, 0, q') - g, c = ID(q, q', q'') - g, the
        three sets of samples in one call of ``rneaInParallel`` on the configurations mapped to the tree once: the
        same numbers as three :meth:`inverse_dynamics_batch` calls (each third mapped to the motors on its own).
        """
        Qt, Vt, At = self._tree_batch(Q, dQ, ddQ)
        n = Qt.shape[0]
        zero = np.zeros_like(Vt)
        tau = self._rnea_batch(np.concatenate([Qt, Qt, Qt]), np.concatenate([zero, zero, Vt]),
                               np.concatenate([zero, Vt, At]))
        to_motor = self.coupling.motor_torque_from_tree.T
        g, gm, gc = (tau[k * n:(k + 1) * n] @ to_motor for k in range(3))
        return gm - g, gc - g, g

    def mechanical_energy(self, q, v) -> float:
        """Kinetic plus potential energy [J] (potential zero at base height)."""
        qt, vt, _ = self.tree_state(q, v, np.zeros(self.nq))
        return float(pin.computeKineticEnergy(self.model, self.data, qt, vt)
                     + pin.computePotentialEnergy(self.model, self.data, qt))

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self, q) -> np.ndarray:
        """Hand pose in the base frame, 4x4 homogeneous matrix [m]."""
        q = check_vector("q", q, self.nq)
        qt = self.coupling.tree_from_q @ q + self.coupling.tree_offset
        pin.framesForwardKinematics(self.model, self.data, qt)
        return self.data.oMf[self.hand_frame_id].homogeneous.copy()

    def hand_position_rpy(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Hand position [m] and roll-pitch-yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll)) in the base frame."""
        from .rotations import matrix_to_rpy_deg

        X = self.forward_kinematics(q)
        return X[:3, 3].copy(), matrix_to_rpy_deg(X[:3, :3])

    def hand_positions(self, Q) -> np.ndarray:
        """Hand positions [m] for stacked configurations (N, nq) -> (N, 3), vectorised over the samples."""
        frame = self.model.frames[self.hand_frame_id]
        return frame_positions_batch(self._joints, int(frame.parentJoint), np.array(frame.placement.translation),
                                     self._tree_batch(Q, configurations_only=True))

    def inverse_kinematics(self, position_m, rpy_deg, *, point_name: str = "pose", q_ref=None) -> np.ndarray:
        """Joint vector [rad] inside the joint limits reaching a hand pose (the arm's IK solver).

        Args:
            position_m: hand position in the base frame [m].
            rpy_deg: roll, pitch, yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll)).
            point_name: name of the point, used in error messages.
            q_ref: the previous point [rad]: the solution closest to it (its branch) is preferred.

        Raises:
            InvalidInputError: a non-finite or ill-shaped input.
            UnreachablePoseError: the pose is out of reach.
            JointLimitError: every solution found violates a joint limit.
        """
        p = check_vector(f"{point_name}: position_m", position_m, 3)
        rpy = check_vector(f"{point_name}: rpy_deg", rpy_deg, 3)
        if q_ref is not None:
            q_ref = check_vector(f"{point_name}: q_ref", q_ref, self.nq)
        return self.ik_solver.solve(self, p, rpy, point_name=point_name, q_ref=q_ref)

    def listing_inverse_kinematics(self, pose_rad, *, point_name: str = "pose", q_ref=None) -> np.ndarray:
        """The thesis program's own IK of a pose (x, y, z [m], roll, pitch, yaw [rad]) [rad].

        The planner's faithful variants use it; an arm without a listing of its own (a URDF arm) returns its IK
        solver's solution of the pose nearest q_ref [rad] (the listing's solver ignores q_ref).

        Raises:
            JointLimitError, UnreachablePoseError: as the arm's IK solver.
        """
        pose = check_vector(f"{point_name}: pose", pose_rad, 6)
        if q_ref is not None:
            q_ref = check_vector(f"{point_name}: q_ref", q_ref, self.nq)
        return self.ik_solver.listing_solve(self, pose, point_name=point_name, q_ref=q_ref)

    def hand_jacobian(self, q) -> np.ndarray:
        """6 x nq Jacobian: q_dot -> (linear [m/s], angular [rad/s]) hand velocity in the base frame."""
        q = check_vector("q", q, self.nq)
        qt = self.coupling.tree_from_q @ q + self.coupling.tree_offset
        J = pin.computeFrameJacobian(self.model, self.data, qt, self.hand_frame_id,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        # (Pinocchio returns a 6 x 1 Jacobian as a vector: a one-joint arm)
        return np.reshape(J, (6, self.model.nv)) @ self.coupling.tree_from_q

    def hand_jacobian_dot(self, q, v) -> np.ndarray:
        """Time derivative of :meth:`hand_jacobian` along v [rad/s], 6 x nq."""
        q, v = check_vector("q", q, self.nq), check_vector("v", v, self.nq)
        qt, vt, _ = self._tree_state(q, v, np.zeros(self.nq))
        pin.computeJointJacobiansTimeVariation(self.model, self.data, qt, vt)
        pin.updateFramePlacements(self.model, self.data)
        Jd = pin.getFrameJacobianTimeVariation(self.model, self.data, self.hand_frame_id,
                                               pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.reshape(Jd, (6, self.model.nv)) @ self.coupling.tree_from_q

    def summary(self) -> str:
        """A human-readable summary of the model (masses, limits, gravity)."""
        lim = self.limits
        lines = [f"{self.description} (Pinocchio {pin.__version__}): tree of {self.model.njoints - 1} joints, "
                 f"gravity {self.gravity_m_s2:g} m/s^2, hand frame {self.end_effector!r}",
                 f"total mass {sum(i.mass for i in self.model.inertias):.2f} kg",
                 "joint  q_min       q_max       qd_max      motor                tau_max[N m]"]
        for i in range(self.nq):
            rev = self.joint_kinds[i] == REVOLUTE
            conv, unit = (math.degrees, "deg") if rev else (float, "m")
            lo, hi = conv(lim.q_lower_rad[i]), conv(lim.q_upper_rad[i])
            lines.append(f"  {i + 1}  {lo:8.1f}{unit:>4} {hi:8.1f}{unit:>4} {lim.qd_max_rad_s[i]:6.2f} "
                         f"{'rad/s' if rev else 'm/s'}  {self.motor_names[i]:20s} "
                         f"{lim.tau_max_nm[i]:7.1f}")
        return "\n".join(lines)
