"""URDF arms (UR5, Panda, arbitrary trees): limits, dynamics against pinocchio.rnea, numerical IK, errors."""

import math
import re

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trajopt.core.errors import InvalidInputError, JointLimitError, TrajoptError, UnreachablePoseError
from trajopt.core.robots import Arm, JointLimits, SerialRobot, from_urdf, make_robot, panda, ur5
from trajopt.core.robots.rotations import rotation_angle_rad
from trajopt.core.robots.symbolic import SymbolicRobot, rnea_tree_expr
from trajopt.core.robots.urdf import PANDA_URDF, UR5_URDF, example_robot_data_urdf
from trajopt.core.trajectory import Trajectory
from trajopt.core.validation import validate

RNEA_TOLERANCE_NM = 1e-9  # [N m] every evaluator against pinocchio.rnea (all float64; measured ~1e-13)
BATCH_TOLERANCE_NM = 1e-12  # [N m] batched vs single-sample calls of the same Pinocchio algorithm
FK_TOLERANCE_M = 1e-12  # [m] numpy / symbolic forward kinematics vs Pinocchio
IK_POSITION_M = 1e-9  # [m] FK(IK(FK(q))) vs FK(q)
IK_ROTATION_RAD = 1e-9  # [rad]
IK_ROUND_TRIPS = 1000  # random in-limit configurations per arm
IK_SUCCESS_FRACTION = 0.99  # at least this fraction of round trips must succeed; the rest must raise clearly
JACOBIAN_FD_STEP = 1e-6
JACOBIAN_FD_TOL = 1e-8  # central differences: O(h^2) ~ 1e-12 plus round-off ~ 1e-10
GRAVITY_M_S2 = 9.80621


@pytest.fixture(scope="module")
def arms():
    return {"ur5": ur5(), "panda": panda()}


def _reference_model(name):
    """An independent Pinocchio model of the same URDF (fingers locked for the Panda), gravity set explicitly."""
    path = example_robot_data_urdf(UR5_URDF if name == "ur5" else PANDA_URDF)
    model = pin.buildModelFromUrdf(str(path))
    if name == "panda":
        ids = [model.getJointId(f"panda_finger_joint{k}") for k in (1, 2)]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY_M_S2]), np.zeros(3))
    return model


def _random_states(rng, robot, n):
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    return (rng.uniform(lo, hi, (n, robot.nq)), rng.uniform(-3.0, 3.0, (n, robot.nq)),
            rng.uniform(-20.0, 20.0, (n, robot.nq)))


def test_ur5_and_panda_limits_come_from_the_urdf(arms):
    u, p = arms["ur5"], arms["panda"]
    np.testing.assert_array_equal(u.limits.tau_max_nm, [150, 150, 150, 28, 28, 28])
    np.testing.assert_array_equal(p.limits.tau_max_nm, [87, 87, 87, 87, 12, 12, 12])
    assert (u.nq, p.nq) == (6, 7)
    assert p.joint_names == tuple(f"panda_joint{k}" for k in range(1, 8))  # fingers locked
    np.testing.assert_allclose(p.limits.q_lower_rad[3], -3.0718, rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.limits.qd_max_rad_s[4:], 2.61, rtol=0, atol=1e-12)
    assert u.limits.qdd_max_rad_s2 is None and p.limits.qdd_max_rad_s2 is None  # a URDF has none
    np.testing.assert_array_equal(u.listing_point_zero_rad, u.limits.q_upper_rad)
    assert (u.end_effector, p.end_effector) == ("tool0", "panda_hand_tcp")
    for r in (u, p):
        assert r.model.gravity.linear[2] == -GRAVITY_M_S2
        assert isinstance(r, SerialRobot)
        np.testing.assert_array_equal(r.tree_from_q, np.eye(r.nq))
        np.testing.assert_array_equal(r.motor_torque_from_tree, np.eye(r.nq))


def test_limit_overrides_and_acceleration_limits():
    r = ur5(tau_max_nm=[100, 100, 100, 20, 20, 20], qd_max_rad_s=1.0, qdd_max_rad_s2=8.0,
            q_lower_rad=-math.pi, q_upper_rad=math.pi, gravity_m_s2=9.81)
    np.testing.assert_array_equal(r.limits.tau_max_nm, [100, 100, 100, 20, 20, 20])
    np.testing.assert_array_equal(r.limits.qd_max_rad_s, np.ones(6))
    np.testing.assert_array_equal(r.limits.qdd_max_rad_s2, np.full(6, 8.0))
    np.testing.assert_array_equal(r.limits.q_upper_rad, np.full(6, math.pi))
    assert r.gravity_m_s2 == 9.81
    assert make_robot("ur5").limits.tau_max_nm[0] == 150.0


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_every_dynamics_evaluator_agrees_with_pinocchio_rnea(arms, name):
    robot, model = arms[name], _reference_model(name)
    data = model.createData()
    rng = np.random.default_rng(12)
    Q, V, A = _random_states(rng, robot, 40)
    ref = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(Q, V, A, strict=True)])
    ref_g = np.array([pin.rnea(model, data, q, 0 * q, 0 * q) for q in Q])
    assert np.max(np.abs(ref)) > 10.0  # the states load the motors: the comparison is not vacuous
    sym = SymbolicRobot(robot)
    single = np.array([robot.inverse_dynamics(q, v, a) for q, v, a in zip(Q, V, A, strict=True)])
    symbolic = np.array([np.array(sym.inverse_dynamics(q, v, a)).ravel() for q, v, a in zip(Q, V, A, strict=True)])
    for tau in (single, robot.inverse_dynamics_batch(Q, V, A), symbolic):
        np.testing.assert_allclose(tau, ref, rtol=0, atol=RNEA_TOLERANCE_NM)
    np.testing.assert_allclose(robot.gravity_torque_batch(Q), ref_g, rtol=0, atol=RNEA_TOLERANCE_NM)
    np.testing.assert_allclose(robot.inverse_dynamics_batch(Q, V, A), single, rtol=0, atol=BATCH_TOLERANCE_NM)
    g, rest = robot.inverse_dynamics_split(Q[0], V[0], A[0])
    np.testing.assert_allclose(g, ref_g[0], rtol=0, atol=RNEA_TOLERANCE_NM)
    np.testing.assert_allclose(g + rest, ref[0], rtol=0, atol=RNEA_TOLERANCE_NM)
    # hand positions: numpy batch and symbolic against Pinocchio's frame placement
    fid = model.getFrameId(robot.end_effector)
    ref_hand = []
    for q in Q:
        pin.framesForwardKinematics(model, data, q)
        ref_hand.append(data.oMf[fid].translation.copy())
    np.testing.assert_allclose(robot.hand_positions(Q), ref_hand, rtol=0, atol=FK_TOLERANCE_M)
    np.testing.assert_allclose(np.array(sym.hand_position(Q[0])).ravel(), ref_hand[0], rtol=0, atol=FK_TOLERANCE_M)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_validator_torques_are_pinocchio_rnea_of_the_samples(arms, name):
    robot, model = arms[name], _reference_model(name)
    data = model.createData()
    rng = np.random.default_rng(3)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    q0, q1 = lo + (hi - lo) * rng.uniform(0.3, 0.45, robot.nq), lo + (hi - lo) * rng.uniform(0.55, 0.7, robot.nq)
    T = 0.8  # [s] a quintic rest-to-rest motion
    coeffs = np.zeros((1, robot.nq, 6))  # coefficients[0, i, m] multiplies t^m
    d = q1 - q0
    coeffs[0, :, 0], coeffs[0, :, 3], coeffs[0, :, 4], coeffs[0, :, 5] = q0, 10 * d / T ** 3, -15 * d / T ** 4, \
        6 * d / T ** 5
    traj = Trajectory.from_pieces([T], coeffs, [0.0, T])
    rep = validate(traj, robot, np.vstack([q0, q1]), constraint_set="torque")
    _, q, qd, qdd = traj.sample(1e-3)
    tau = np.array([pin.rnea(model, data, *x) for x in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(rep.peak_torque_ratio, np.max(np.abs(tau), axis=0) / robot.limits.tau_max_nm,
                               rtol=0, atol=RNEA_TOLERANCE_NM / np.max(robot.limits.tau_max_nm))
    assert rep.via_joint_error_rad.max() < 1e-12


def _random_tree(rng):
    """A chain of every supported joint type, random placements and inertias, gravity not along an axis."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.3, -0.2, -GRAVITY_M_S2]), np.zeros(3))
    joints = (pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ(),
              pin.JointModelRevoluteUnaligned(*(rng.normal(size=3))), pin.JointModelPX(), pin.JointModelPY(),
              pin.JointModelPZ(), pin.JointModelPrismaticUnaligned(*(rng.normal(size=3))))
    parent = 0
    for k, jm in enumerate(joints):
        parent = model.addJoint(parent, jm, pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)), f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", parent, 0, pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)),
                             pin.FrameType.OP_FRAME))
    return model


def test_revolute_about_any_axis_and_prismatic_joints_agree_with_pinocchio():
    rng = np.random.default_rng(8)
    model = _random_tree(rng)
    data = model.createData()
    n = model.nq
    limits = JointLimits(np.full(n, -2.0), np.full(n, 2.0), np.ones(n), np.ones(n))
    robot = Arm(model, name="tree", end_effector="tip", limits=limits)  # its own data; pin.rnea uses `data`
    assert robot.joint_kinds == ("revolute",) * 4 + ("prismatic",) * 4
    q, v, a = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
    f = ca.Function("f", [q, v, a], [rnea_tree_expr(model, q, v, a)])
    sym = SymbolicRobot(robot)
    Q, V, A = (rng.normal(size=(25, n)) for _ in range(3))
    ref = np.array([pin.rnea(model, data, *x) for x in zip(Q, V, A, strict=True)])
    np.testing.assert_allclose(robot.inverse_dynamics_batch(Q, V, A), ref, rtol=0, atol=RNEA_TOLERANCE_NM)
    np.testing.assert_allclose([np.array(f(*x)).ravel() for x in zip(Q, V, A, strict=True)], ref, rtol=0,
                               atol=RNEA_TOLERANCE_NM)
    hand = []
    for x in Q:
        pin.framesForwardKinematics(model, data, x)
        hand.append(data.oMf[model.getFrameId("tip")].translation.copy())
    np.testing.assert_allclose(robot.hand_positions(Q), hand, rtol=0, atol=FK_TOLERANCE_M)
    np.testing.assert_allclose([np.array(sym.hand_position(x)).ravel() for x in Q], hand, rtol=0, atol=FK_TOLERANCE_M)


URDF_WITH_CONTINUOUS_AND_PRISMATIC = """<?xml version="1.0"?>
<robot name="slider_arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0.2"/><mass value="3.0"/>
    <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.03"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0.1 0"/><mass value="2.0"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0 0 0.05"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="tool"/>
  <joint name="turn" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit effort="40" velocity="2.0"/></joint>
  <joint name="lift" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0.1" rpy="0.3 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit effort="200" velocity="0.5" lower="-0.1" upper="0.4"/></joint>
  <joint name="tilt" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.3 0" rpy="0 0.2 0"/><axis xyz="1 0 0"/>
    <limit effort="15" velocity="3.0" lower="-1.5" upper="1.5"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0 0 0.1"/></joint>
</robot>
"""


@pytest.mark.parametrize("turn_axis", ["0 0 1", "0 0.6 0.8"])  # an aligned and an unaligned continuous joint
def test_urdf_with_continuous_and_prismatic_joints(tmp_path, turn_axis):
    path = tmp_path / "slider_arm.urdf"
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC.replace('<axis xyz="0 0 1"/>', f'<axis xyz="{turn_axis}"/>'))
    robot = from_urdf(path, end_effector="tool")
    assert robot.name == "slider_arm" and robot.joint_kinds == ("revolute", "prismatic", "revolute")
    np.testing.assert_allclose(robot.limits.q_lower_rad, [-2 * math.pi, -0.1, -1.5], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(robot.limits.tau_max_nm, [40.0, 200.0, 15.0])
    original = pin.buildModelFromUrdf(str(path))  # turn is a continuous joint there: q = (cos, sin)
    original.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY_M_S2]), np.zeros(3))
    data = original.createData()
    rng = np.random.default_rng(5)
    Q, V, A = _random_states(rng, robot, 10)
    for q, v, a in zip(Q, V, A, strict=True):
        q_orig = np.r_[math.cos(q[0]), math.sin(q[0]), q[1:]]
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), pin.rnea(original, data, q_orig, v, a),
                                   rtol=0, atol=RNEA_TOLERANCE_NM)
        pin.framesForwardKinematics(original, data, q_orig)
        np.testing.assert_allclose(robot.forward_kinematics(q), data.oMf[original.getFrameId("tool")].homogeneous,
                                   rtol=0, atol=FK_TOLERANCE_M)
    sym = SymbolicRobot(robot)
    np.testing.assert_allclose(np.array(sym.inverse_dynamics(Q[0], V[0], A[0])).ravel(),
                               robot.inverse_dynamics(Q[0], V[0], A[0]), rtol=0, atol=RNEA_TOLERANCE_NM)


def test_urdf_errors_say_what_to_do(tmp_path):
    with pytest.raises(InvalidInputError, match="does not exist"):
        from_urdf(tmp_path / "none.urdf", end_effector="tool")
    path = tmp_path / "arm.urdf"
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC)
    with pytest.raises(InvalidInputError, match="no frame 'gripper'.*tool"):
        from_urdf(path, end_effector="gripper")
    with pytest.raises(InvalidInputError, match="no joint 'wrist' to lock"):
        from_urdf(path, end_effector="tool", locked_joints=("wrist",))
    with pytest.raises(InvalidInputError, match="tau_max_nm must have 3 values"):
        from_urdf(path, end_effector="tool", tau_max_nm=[1.0, 2.0])
    with pytest.raises(InvalidInputError, match=r"qd_max_rad_s of joint 2 \(lift\) is 0, not a finite positive limit"):
        from_urdf(path, end_effector="tool", qd_max_rad_s=[1.0, 0.0, 1.0])
    with pytest.raises(InvalidInputError, match="lower limit"):
        from_urdf(path, end_effector="tool", q_lower_rad=0.5, q_upper_rad=0.2)
    path.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(InvalidInputError, match="cannot read URDF"):
        from_urdf(path, end_effector="a")
    with pytest.raises(InvalidInputError, match="shape \\(N, 6\\)"):
        ur5().inverse_dynamics_batch(np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((3, 5)))


def test_locked_joint_at_a_value(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC)
    full = from_urdf(path, end_effector="tool")
    locked = from_urdf(path, end_effector="tool", locked_joints={"lift": 0.2})
    assert locked.joint_names == ("turn", "tilt")
    q = np.array([0.4, -0.7])
    np.testing.assert_allclose(locked.forward_kinematics(q), full.forward_kinematics([0.4, 0.2, -0.7]), rtol=0,
                               atol=FK_TOLERANCE_M)
    tau_full = full.inverse_dynamics([0.4, 0.2, -0.7], [0.5, 0.0, 1.0], [1.0, 0.0, -2.0])
    np.testing.assert_allclose(locked.inverse_dynamics(q, [0.5, 1.0], [1.0, -2.0]), tau_full[[0, 2]], rtol=0,
                               atol=RNEA_TOLERANCE_NM)


# (text replaced in URDF_WITH_CONTINUOUS_AND_PRISMATIC, the message expected): urdfdom reads a bad number in an
# <inertial> by dropping the link's inertia, with a line on stderr, and Pinocchio accepts negative masses
BAD_URDFS = {
    "mass not a number": (('<mass value="2.0"/>', '<mass value="abc"/>'),
                          'link "l2": <mass value="abc"> is not a finite number'),
    "mass nan": (('<mass value="2.0"/>', '<mass value="nan"/>'), 'link "l2": <mass value="nan"> is not a finite'),
    "negative mass": (('<mass value="2.0"/>', '<mass value="-2.0"/>'), 'link "l2": mass -2.0 kg is negative'),
    "inertia not a number": (('iyy="0.04"', 'iyy="x"'), 'link "l1": <inertia iyy="x"> is not a finite number'),
    "inertia term missing": (('ixx="0.05" ', ''), 'link "l1": <inertia> has no ixx'),
    "inertia not positive": (('iyy="0.04"', 'iyy="-1"'), 'link "l1": its rotational inertia has a negative eigen'),
    "centre of mass of two numbers": (('<origin xyz="0 0.1 0"/>', '<origin xyz="0 0.1"/>'),
                                      'link "l2": <origin xyz="0 0.1"> is not three finite numbers'),
    "zero axis": (('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>'), 'joint "tilt": <axis xyz="0 0 0"> has zero length'),
    "axis too short to normalise": (('<axis xyz="1 0 0"/>', '<axis xyz="1e-200 0 0"/>'),
                                    r"joint 'tilt': its axis \(1e-200, 0, 0\) has no direction"),
    "effort nan": (('effort="15"', 'effort="nan"'), 'joint "tilt": <limit effort="nan"> is not a finite number'),
    "revolute without limit": (('<limit effort="15" velocity="3.0" lower="-1.5" upper="1.5"/>', ''),
                               'joint "tilt": a revolute joint needs <limit'),
    "last link massless": (('<mass value="1.0"/>\n    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" '
                            'izz="0.01"/>', '<mass value="0.0"/>\n    <inertia ixx="0" ixy="0" ixz="0" iyy="0" '
                            'iyz="0" izz="0"/>'), r"joint 3 \(tilt\) moves no mass or inertia"),
    "every joint fixed": (('type="continuous"', 'type="fixed"', 'type="prismatic"', 'type="fixed"',
                           'type="revolute"', 'type="fixed"'), "no movable joint"),
}


@pytest.mark.parametrize("name", sorted(BAD_URDFS))
def test_a_malformed_urdf_is_refused_naming_the_element(tmp_path, name):
    """Every number urdfdom reads is checked first, since it silently drops a bad <inertial>."""
    replacements, message = BAD_URDFS[name]
    text = URDF_WITH_CONTINUOUS_AND_PRISMATIC
    for old, new in zip(replacements[::2], replacements[1::2], strict=True):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.raises(InvalidInputError, match=message):
        from_urdf(path, end_effector="tool")


BAD_ARGUMENTS = {  # from_urdf keyword arguments on URDF_WITH_CONTINUOUS_AND_PRISMATIC: the message expected
    "locked at nan": ({"locked_joints": {"lift": math.nan}}, "joint 'lift' locked at nan: give a finite number"),
    "locked at a string": ({"locked_joints": {"lift": "up"}}, "joint 'lift' locked at 'up'"),
    "locked outside its limits": ({"locked_joints": {"lift": 0.5}}, r"locked at 0.5, outside its limits \[-0.1, 0.4\]"),
    "locked by number": ({"locked_joints": [1]}, "locked_joints holds 1; give joint names"),
    "every joint locked": ({"locked_joints": ("turn", "lift", "tilt")}, "no movable joint"),
    "torque limits of strings": ({"tau_max_nm": "abc"}, "tau_max_nm must be numbers, got 'abc'"),
    "gravity as a string": ({"gravity_m_s2": "9.8"},
                            r"gravity_m_s2 must be a number in \[0, 1000\] m/s\^2 \(along -z\), got the text '9.8'"),
    "gravity 1e300": ({"gravity_m_s2": 1e300}, r"gravity_m_s2 must be a number in \[0, 1000\]"),
    "hand frame None": ({"end_effector": None}, "end_effector and name must be strings, got None"),
    "name a number": ({"name": 5}, "end_effector and name must be strings"),
    "listing point 0 of 2 values": ({"listing_point_zero_rad": [1.0, 2.0]}, "point_zero_rad must have 3 values"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARGUMENTS))
def test_bad_from_urdf_arguments_raise_the_package_error(tmp_path, case):
    path = tmp_path / "arm.urdf"
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC)
    kwargs, message = BAD_ARGUMENTS[case]
    with pytest.raises(InvalidInputError, match=message):
        from_urdf(path, **{"end_effector": "tool", **kwargs})
    with pytest.raises(InvalidInputError, match="URDF path must be a file name, got None"):
        from_urdf(None, end_effector="tool")


def test_a_prismatic_joint_is_spoken_of_in_metres(tmp_path):
    """Limits of a prismatic joint are given in m in the messages, and q_deg (degrees) is refused for it."""
    from trajopt.core.tasks import load_task

    (tmp_path / "arm.urdf").write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC)
    robot = from_urdf(tmp_path / "arm.urdf", end_effector="tool")
    head = 'urdf = "arm.urdf"\nend_effector = "tool"\n[[points]]\nq_rad = [0.1, 0.0, 0.2]\n[[points]]\n'
    (tmp_path / "far.toml").write_text(head + "q_rad = [0.3, 0.5, 0.2]\n")
    with pytest.raises(JointLimitError, match=r"point 2: lift = 0.5000 m is outside \[-0.100, 0.400\] m"):
        load_task(tmp_path / "far.toml").joint_points(robot)
    (tmp_path / "deg.toml").write_text(head.replace("q_rad", "q_deg") + "q_deg = [20, 0.1, 10]\n")
    with pytest.raises(InvalidInputError, match=r"point 1: q_deg gives degrees, but joint 2 \(lift\).*give q_rad"):
        load_task(tmp_path / "deg.toml").joint_points(robot)


_NUMBER_ATTRIBUTE = re.compile(r'(xyz|rpy|value|ixx|ixy|ixz|iyy|iyz|izz|lower|upper|effort|velocity)="([^"]*)"')


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.integers(min_value=0), value=st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4).map(lambda v: " ".join(map(repr, v))),
    st.text(alphabet="0123456789.-+eE naif", max_size=12)))
def test_any_number_of_a_urdf_replaced_gives_a_sound_robot_or_the_package_error(tmp_path, which, value):
    """Fuzzing: one number of the URDF replaced by anything; either a robot with finite, positive-definite dynamics
    is built, or InvalidInputError is raised (never another exception, never a silently massless link)."""
    matches = list(_NUMBER_ATTRIBUTE.finditer(URDF_WITH_CONTINUOUS_AND_PRISMATIC))
    m = matches[which % len(matches)]
    text = URDF_WITH_CONTINUOUS_AND_PRISMATIC[:m.start(2)] + value + URDF_WITH_CONTINUOUS_AND_PRISMATIC[m.end(2):]
    path = tmp_path / "fuzz.urdf"
    path.write_text(text)
    try:
        robot = from_urdf(path, end_effector="tool")
    except InvalidInputError:
        return
    q = 0.5 * (np.asarray(robot.limits.q_lower_rad) + np.asarray(robot.limits.q_upper_rad))
    tau = robot.inverse_dynamics(q, np.ones(robot.nq), np.ones(robot.nq))
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(robot.limits.tau_max_nm))
    if m.group(1) == "value":  # a mass that was accepted is the number written, not a dropped inertia
        assert sum(i.mass for i in robot.model.inertias) == pytest.approx(
            6.0 - float(m.group(2)) + float(value), rel=1e-12)


def test_a_mass_followed_by_a_blank_is_refused_not_dropped(tmp_path):
    # urdfdom drops a link's inertia on "1 " (found by the fuzzing above, seed-dependent); " 1" it reads as 1
    path = tmp_path / "blank.urdf"
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC.replace('mass value="1.0"', 'mass value="1 "', 1))
    with pytest.raises(InvalidInputError, match=r'link "l3": <mass value="1 "> is not a finite number'):
        from_urdf(path, end_effector="tool")
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC.replace('mass value="1.0"', 'mass value=" 1"', 1))
    assert sum(i.mass for i in from_urdf(path, end_effector="tool").model.inertias) == pytest.approx(6.0, rel=1e-12)


URDF_ONE_JOINT = """<robot name="one_joint">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hand"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="60" velocity="3"/></joint>
  <joint name="jh" type="fixed"><parent link="l1"/><child link="hand"/><origin xyz="0.5 0 0"/></joint>
</robot>
"""


def test_a_one_joint_arm_has_a_6_by_1_jacobian_and_plans(tmp_path):
    """Pinocchio returns a one-joint arm's 6 x 1 Jacobians as vectors (the IK and the Jacobians broke on them)."""
    from trajopt.bench.registry import solve
    from trajopt.core.tasks import Task, ViaPoint

    path = tmp_path / "one.urdf"
    path.write_text(URDF_ONE_JOINT)
    robot = from_urdf(path, end_effector="hand")
    q, h = np.array([0.4]), JACOBIAN_FD_STEP
    J = robot.hand_jacobian(q)
    assert J.shape == (6, 1) and robot.hand_jacobian_dot(q, np.array([1.0])).shape == (6, 1)
    Xp, Xm = robot.forward_kinematics(q + h), robot.forward_kinematics(q - h)
    np.testing.assert_allclose(J[:3, 0], (Xp[:3, 3] - Xm[:3, 3]) / (2 * h), rtol=0, atol=JACOBIAN_FD_TOL)
    np.testing.assert_allclose(J[3:, 0], [0.0, 1.0, 0.0], rtol=0, atol=JACOBIAN_FD_TOL)  # about y
    pose = robot.forward_kinematics(q)
    rpy = np.degrees(pin.rpy.matrixToRpy(pose[:3, :3]))
    np.testing.assert_allclose(robot.inverse_kinematics(pose[:3, 3], rpy, q_ref=[0.0]), q, rtol=0, atol=1e-9)
    task = Task(tuple(ViaPoint(q_rad=(a,), command="MOVEA", name=f"P{k + 1}") for k, a in enumerate((0.0, 0.7, 1.4))),
                name="one", robot=robot.name)
    # one joint has no velocity product terms: at constant speed its torque is gravity alone, so in the torque set
    # the thesis's step 6 finds no bound on the plateau speed (k^2 unbounded) and says so instead of diverging
    ap = {"initial_acceleration_rad_s2": 5.0}
    res = solve("ap", robot, task, ap)
    assert res.status.value == "not_converged" and "do not bound its speed" in res.message, res.message
    for method, options in (("ap", {**ap, "constraint_set": "torque+speed"}), ("ap_plus", {}), ("toppra", {})):
        res = solve(method, robot, task, options)
        assert res.ok, f"{method}: {res.message}"
        rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set,
                       step_s=1e-3)
        assert rep.passed or method == "ap", f"{method}: {rep.failures}"  # AP holds its limits to 5 %


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_hand_jacobian_against_finite_differences(arms, name):
    robot = arms[name]
    rng = np.random.default_rng(4)
    h = JACOBIAN_FD_STEP
    for q in _random_states(rng, robot, 5)[0]:
        J, X = robot.hand_jacobian(q), robot.forward_kinematics(q)
        J_fd = np.zeros_like(J)
        for i in range(robot.nq):
            e = np.zeros(robot.nq)
            e[i] = h
            Xp, Xm = robot.forward_kinematics(q + e), robot.forward_kinematics(q - e)
            J_fd[:3, i] = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
            dR = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h) @ X[:3, :3].T
            J_fd[3:, i] = [dR[2, 1], dR[0, 2], dR[1, 0]]
        np.testing.assert_allclose(J, J_fd, rtol=0, atol=JACOBIAN_FD_TOL)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_ik_round_trip_on_random_in_limit_configurations(arms, name):
    robot = arms[name]
    rng = np.random.default_rng(2024)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    ok, failures = 0, []
    for k in range(IK_ROUND_TRIPS):
        q = rng.uniform(lo, hi)
        pos, rpy = robot.hand_position_rpy(q)
        try:
            q_ik = robot.inverse_kinematics(pos, rpy, point_name=f"sample {k}")
        except TrajoptError as exc:
            failures.append(str(exc))
            continue
        assert np.all(q_ik >= lo) and np.all(q_ik <= hi)
        X, X_ik = robot.forward_kinematics(q), robot.forward_kinematics(q_ik)
        assert np.linalg.norm(X_ik[:3, 3] - X[:3, 3]) < IK_POSITION_M
        assert rotation_angle_rad(X_ik[:3, :3], X[:3, :3]) < IK_ROTATION_RAD
        ok += 1
    assert ok >= IK_SUCCESS_FRACTION * IK_ROUND_TRIPS, failures[:3]
    for msg in failures:  # every failure names the point and the pose, and says which limit or what to do
        assert msg.startswith("sample ") and "pose (position" in msg and ("outside" in msg or "move the point" in msg)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_ik_seeded_from_the_previous_point_stays_on_its_branch(arms, name):
    robot = arms[name]
    rng = np.random.default_rng(77)
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    for _ in range(50):
        q = lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.nq)
        q_ref = q + rng.uniform(-0.05, 0.05, robot.nq)  # [rad] the previous point, a little away
        pos, rpy = robot.hand_position_rpy(q)
        q_ik = robot.inverse_kinematics(pos, rpy, q_ref=q_ref)
        if robot.nq == 6:  # the UR5: the nearby solution is q itself
            np.testing.assert_allclose(q_ik, q, rtol=0, atol=1e-8)
        else:  # the redundant Panda: a nearby solution on the same branch
            assert np.max(np.abs(q_ik - q)) < 0.2


def test_ik_errors_name_the_pose(arms):
    robot = arms["ur5"]
    with pytest.raises(UnreachablePoseError, match=r"far: no inverse-kinematics solution for pose \(position "
                                                   r"\[3.0, 0.0, 0.5\] m.*out of reach of ur5"):
        robot.inverse_kinematics([3.0, 0.0, 0.5], [0.0, 90.0, 0.0], point_name="far")
    narrow = ur5(q_lower_rad=[-0.5, -math.pi, -math.pi, -math.pi, -math.pi, -math.pi],
                 q_upper_rad=[0.5, math.pi, math.pi, math.pi, math.pi, math.pi])
    pos, rpy = narrow.hand_position_rpy([1.8, -1.0, 1.2, -0.5, 1.0, 0.3])  # the other branch: 1.8 - pi + ...
    with pytest.raises(JointLimitError, match=r"behind: .*shoulder_pan_joint = .* outside \[-28.6 deg, 28.6 deg\]"):
        narrow.inverse_kinematics(pos, rpy, point_name="behind")
    with pytest.raises(InvalidInputError, match="position_m"):
        robot.inverse_kinematics([np.nan, 0.0, 0.5], [0.0, 90.0, 0.0])


def test_a_closed_chain_urdf_arm_supplies_its_motor_coupling(tmp_path):
    # A made-up closure on the slider arm: the tilt joint follows the turn joint (tilt = 0.5 - 2 turn), and the
    # second motor drives turn + lift. Motor torques follow by virtual work: tau_u . u_dot = tau_tree . qt_dot.
    from trajopt.core.robots import MotorCoupling

    path = tmp_path / "arm.urdf"
    path.write_text(URDF_WITH_CONTINUOUS_AND_PRISMATIC)
    C = np.array([[1.0, 0.0], [0.0, 1.0], [-2.0, 0.0]])
    coupling = MotorCoupling(C, np.array([0.0, 0.0, 0.5]), np.array([[1.0, 0.0], [1.0, 1.0]]), np.zeros(2),
                             ("m1", "m2"))
    with pytest.raises(InvalidInputError, match="with a motor coupling, give q_lower_rad"):
        from_urdf(path, end_effector="tool", motor_coupling=coupling)
    robot = from_urdf(path, end_effector="tool", motor_coupling=coupling, q_lower_rad=[-0.5, -0.1],
                      q_upper_rad=[0.5, 0.4], qd_max_rad_s=[2.0, 0.5], tau_max_nm=[40.0, 200.0])
    assert robot.nq == 2 and robot.joint_names == ("q1", "q2") and robot.motor_names == ("m1", "m2")
    full = from_urdf(path, end_effector="tool")
    sym = SymbolicRobot(robot)
    rng = np.random.default_rng(9)
    for _ in range(10):
        q, v, a = rng.uniform(-0.4, 0.4, 2), rng.normal(size=2), rng.normal(size=2)
        qt, vt, at = C @ q + [0.0, 0.0, 0.5], C @ v, C @ a
        tau_tree = full.inverse_dynamics(qt, vt, at)
        tau = robot.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(tau @ (robot.motor_from_q @ v), tau_tree @ vt, rtol=0, atol=RNEA_TOLERANCE_NM)
        np.testing.assert_allclose(np.array(sym.inverse_dynamics(q, v, a)).ravel(), tau, rtol=0,
                                   atol=RNEA_TOLERANCE_NM)
        np.testing.assert_allclose(robot.forward_kinematics(q), full.forward_kinematics(qt), rtol=0,
                                   atol=FK_TOLERANCE_M)
    np.testing.assert_allclose(robot.inverse_dynamics_batch(q[None], v[None], a[None])[0], tau, rtol=0,
                               atol=BATCH_TOLERANCE_NM)


def test_arm_constructor_checks_its_parts(arms):
    u = arms["ur5"]
    with pytest.raises(InvalidInputError, match="limits for 5 joints, the arm has 6"):
        Arm(u.model, name="x", end_effector="tool0", limits=JointLimits(*(np.ones(5),) * 4))
    from trajopt.core.robots import MotorCoupling

    with pytest.raises(InvalidInputError, match="maps 7 tree coordinates, the model has 6"):
        Arm(u.model, name="x", end_effector="tool0", limits=u.limits, coupling=MotorCoupling.identity(7))
