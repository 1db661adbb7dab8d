"""Plain-numpy port of the thesis's closed-chain inverse dynamics (ASEA IRB robot).

Provenance: Tetreault (1989), appendix E, as repaired in
``/work/shared/oracle/tetreault_asea.F``: BLOCK DATA (lines 69-111; repair R04,
link 6 Izz = .015), CHAIN2 (810-835), INITIA (2832-2926), CDYNA (2929-2995),
NEWTON (2998-3139: Luh-Walker-Paul recursion, acceleration pass VD/F/SF/SN -> TA
and separate gravity pass VDG/FG/SFG/SNG -> TG), CHAINE (3142-3170: Lagrange
multipliers closing the parallelogram), INIT2 (3173-3212: DC, DC1), RHD (3251-3280).

Fortran index conventions are kept: arrays are 1-based (row 0 unused) and index
``i`` is the frame of link ``i - 1`` (1 is the base). Chain 1 is the arm
theta1..theta6 (indices 2..7; payload RM(8,1) is a point mass at the last frame
origin); chain 2 is (zero-mass link at theta1, crank theta1', rod theta2') at
indices 2..4. Independent reference: no Pinocchio. float64 (the program: REAL*4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

PI = np.pi
G = 9.80621  # VDG(3,1) in NEWTON [m/s^2]
ZO = np.array([0.0, 0.0, 1.0])
XO = np.array([1.0, 0.0, 0.0])
YO = np.array([0.0, 1.0, 0.0])

# BLOCK DATA, as XL(j, chain) etc. with j and chain 0-based here.
XL = ((0.69, 0.69, 0.67, 0.0, 0.1, 0.2), (0.14, 0.69, 0.14))
XMASS = ((60.0, 16.0, 12.0, 0.0, 2.75, 4.0, 2.0), (16.0, 1.75))
XINERT = (
    (
        (2.2, 2.1, 0.7),
        (0.06, 0.65, 0.64),
        (0.05, 0.63, 0.62),
        (0.0, 0.0, 0.0),
        (0.006, 0.0015, 0.005),
        (0.002, 0.015, 0.015),
    ),
    ((0.05, 0.075, 0.095), (0.0005, 0.07, 0.07)),
)
XLC = ((0.345, 0.345, 0.265, 0.0, 0.025, 0.1), (0.35, 0.345))


@dataclass(frozen=True)
class _Init:
    """COMMON /INIT/: ALPHA(8,2), RM(8,2), RI(3,7,2), P(3,7,2), S(3,7,2), 1-based.

    Attributes:
        alpha: Twist angles, ``alpha[i, ichain]``.
        rm: Link masses, ``rm[i, ichain]`` (``rm[8, 1]`` is the payload).
        ri: Principal inertias (Ixx, Iyy, Izz), ``ri[i, ichain]``.
        p: Origin of frame i-1 relative to frame i-2, in frame i-1, ``p[i, ichain]``.
        s: Centre of mass relative to the origin of frame i-1, ``s[i, ichain]``.
    """

    alpha: FloatArray
    rm: FloatArray
    ri: FloatArray
    p: FloatArray
    s: FloatArray


def _initia() -> _Init:
    """Port of INITIA part B; returns the filled COMMON /INIT/ of both chains."""
    alpha = np.zeros((9, 3))
    alpha[2, 1] = alpha[5, 1] = alpha[6, 1] = PI / 2.0
    alpha[2, 2] = PI / 2.0
    rm = np.zeros((9, 3))
    ri = np.zeros((9, 3, 3))
    p = np.zeros((9, 3, 3))
    s = np.zeros((9, 3, 3))
    # Chain 1.
    axes1 = (YO, XO, XO, ZO, YO, XO)
    for j in range(1, 7):
        i = j + 1
        rm[i, 1] = XMASS[0][j - 1]
        ri[i, 1] = XINERT[0][j - 1]
        p[i, 1] = XL[0][j - 1] * axes1[j - 1]
        s[i, 1] = (XLC[0][j - 1] - XL[0][j - 1]) * axes1[j - 1]
    rm[8, 1] = XMASS[0][6]
    # Chain 2: link at theta1 with no mass, then crank and rod.
    p[2, 2] = XL[0][0] * YO
    s[2, 2] = (XLC[0][0] - XL[0][0]) * YO
    for j in range(1, 3):
        i = j + 2
        rm[i, 2] = XMASS[1][j - 1]
        ri[i, 2] = XINERT[1][j - 1]
        p[i, 2] = XL[1][j - 1] * XO
        s[i, 2] = (XLC[1][j - 1] - XL[1][j - 1]) * XO
    return _Init(alpha, rm, ri, p, s)


INIT = _initia()


def _rhd(theta: float, alpha: float) -> tuple[FloatArray, FloatArray]:
    """Port of RHD: returns (R, R transposed), the DH rotation of frame i into frame i-1."""
    st, ct, sa, ca = np.sin(theta), np.cos(theta), np.sin(alpha), np.cos(alpha)
    r = np.array([[ct, -ca * st, sa * st], [st, ca * ct, -sa * ct], [0.0, sa, ca]])
    return r, r.T


def _newton(
    n: int, t: FloatArray, td: FloatArray, tdd: FloatArray, ichain: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Port of NEWTON: Luh-Walker-Paul joint torques of one open chain.

    Args:
        n: Number of joints of the chain.
        t: Joint angles at indices 2..n+1 (length >= n+3; t[n+2] is set to 0).
        td: Joint rates at indices 2..n+1 [rad/s].
        tdd: Joint accelerations at indices 2..n+1 [rad/s^2].
        ichain: 1 or 2.

    Returns:
        (TF, TA, TG), each 1-based with values at indices 2..n+1 [N m].
    """
    c = INIT
    t = t.copy()
    t[n + 2] = 0.0
    w, wd, vd, vdg = (np.zeros((n + 2, 3)) for _ in range(4))
    f, fg, rn = (np.zeros((n + 2, 3)) for _ in range(3))
    sf, sfg, sn, sng = (np.zeros((n + 3, 3)) for _ in range(4))
    vdg[1] = G * ZO
    # A - Forward pass.
    for i in range(1, n + 1):
        wpi = td[i + 1] * ZO
        _, rt = _rhd(t[i + 1], c.alpha[i + 1, ichain])
        w[i + 1] = rt @ (w[i] + wpi)
        wd[i + 1] = rt @ (np.cross(w[i], wpi) + tdd[i + 1] * ZO + wd[i])
        p, s = c.p[i + 1, ichain], c.s[i + 1, ichain]
        vd[i + 1] = rt @ vd[i] + np.cross(wd[i + 1], p) + np.cross(w[i + 1], np.cross(w[i + 1], p))
        vdg[i + 1] = rt @ vdg[i]
        vdc = np.cross(w[i + 1], np.cross(w[i + 1], s)) + vd[i + 1] + np.cross(wd[i + 1], s)
        f[i + 1] = c.rm[i + 1, ichain] * vdc
        fg[i + 1] = c.rm[i + 1, ichain] * vdg[i + 1]
        xi = np.diag(c.ri[i + 1, ichain])
        rn[i + 1] = xi @ wd[i + 1] + np.cross(w[i + 1], xi @ w[i + 1])
    # B - Backward pass (payload RM(8,1) at the origin of the last frame).
    if ichain == 1:
        sf[n + 2] = c.rm[8, 1] * vd[n + 1]
        sfg[n + 2] = c.rm[8, 1] * vdg[n + 1]
    ta, tg = np.zeros(n + 2), np.zeros(n + 2)
    for i in range(n + 1, 1, -1):
        r, rt = _rhd(t[i + 1], c.alpha[i + 1, ichain])
        sf[i] = r @ sf[i + 1] + f[i]
        sfg[i] = r @ sfg[i + 1] + fg[i]
        pr = rt @ c.p[i, ichain]
        pc = c.p[i, ichain] + c.s[i, ichain]
        sn[i] = r @ (np.cross(pr, sf[i + 1]) + sn[i + 1]) + np.cross(pc, f[i]) + rn[i]
        sng[i] = r @ (np.cross(pr, sfg[i + 1]) + sng[i + 1]) + np.cross(pc, fg[i])
        r, _ = _rhd(t[i], c.alpha[i, ichain])
        ta[i] = (r @ sn[i]) @ ZO
        tg[i] = (r @ sng[i]) @ ZO
    return ta + tg, ta, tg


def _init2(t1: FloatArray, t20: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Port of INIT2: constraint matrices of the parallelogram closure.

    Args:
        t1: Chain-1 angles, 1-based (theta2 = t1[3], theta3 = t1[4]).
        t20: Chain-2 angles, 1-based (theta1' = t20[3], theta2' = t20[4]).

    Returns:
        (DC, DC1) with shapes (6, 2) and (2, 2), 0-based.
    """
    t2, t3, t11, t22 = t1[3], t1[4], t20[3], t20[4]
    t23 = t2 + t3
    t12 = t11 + t22
    beta = t23 - t12
    temp = 1.0 / (XL[1][0] * XL[1][1] * np.sin(beta))
    dc1 = np.array(
        [
            [XL[1][0] * np.cos(t23) * temp, -XL[1][1] * np.cos(t12) * temp],
            [XL[1][0] * np.sin(t23) * temp, -XL[1][1] * np.sin(t12) * temp],
        ]
    )
    dc = np.zeros((6, 2))
    dc[1, 0] = -XL[1][0] * np.sin(t23) + XL[0][1] * np.sin(t2)
    dc[1, 1] = XL[1][0] * np.cos(t23) - XL[0][1] * np.cos(t2)
    dc[2, 0] = -XL[1][1] * np.sin(t12) - XL[1][0] * np.sin(t11)
    dc[2, 1] = XL[1][1] * np.cos(t12) + XL[1][0] * np.cos(t11)
    return dc, dc1


def _chaine(tf1: FloatArray, tf2: FloatArray, dc: FloatArray, dc1: FloatArray) -> FloatArray:
    """Port of CHAINE: motor torques of the closed chain by Lagrange multipliers.

    Args:
        tf1: Chain-1 joint torques, 1-based (indices 2..7).
        tf2: Chain-2 joint torques, 1-based (indices 2..4).
        dc: DC of :func:`_init2`.
        dc1: DC1 of :func:`_init2`.

    Returns:
        TORQUE of motors (theta1, theta2, theta1', theta4, theta5, theta6) [N m].
    """
    xlamda = dc1 @ np.array([tf2[4], tf1[4]])
    tf = np.array([tf1[2] + tf2[2], tf1[3], tf2[3], tf1[5], tf1[6], tf1[7]])
    return tf - dc @ xlamda


def chain2_motion(
    q: FloatArray, qd: FloatArray, qdd: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Port of CHAIN2: motion of (theta1', theta2') from chain 1.

    Args:
        q: Chain-1 angles theta1..theta6 [rad].
        qd: Chain-1 rates [rad/s].
        qdd: Chain-1 accelerations [rad/s^2].

    Returns:
        Angles, rates and accelerations of (theta1', theta2'), each shape (2,).
    """
    return (
        np.array([q[1] + q[2] - PI, 3.0 * PI - q[2]]),
        np.array([qd[1] + qd[2], -qd[2]]),
        np.array([qdd[1] + qdd[2], -qdd[2]]),
    )


def thesis_motor_torques(q: FloatArray, qd: FloatArray, qdd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Motor torques as the thesis program computes them (one CDYNA step).

    Args:
        q: Chain-1 joint angles theta1..theta6 [rad], shape (6,).
        qd: Chain-1 joint rates [rad/s], shape (6,).
        qdd: Chain-1 joint accelerations [rad/s^2], shape (6,).

    Returns:
        (tau_motor, tau_motor_gravity): torques [N m] of the motors (theta1,
        theta2, theta1', theta4, theta5, theta6) as CHAINE's TORQUE, and the
        same with only the gravity terms (TG of both chains through the same
        closure).
    """
    q, qd, qdd = (np.asarray(x, dtype=np.float64).reshape(6) for x in (q, qd, qdd))
    t1, td1, tdd1 = np.zeros(9), np.zeros(9), np.zeros(9)
    t1[2:8], td1[2:8], tdd1[2:8] = q, qd, qdd
    tf1, _, tg1 = _newton(6, t1, td1, tdd1, 1)
    z2, zd2, zdd2 = chain2_motion(q, qd, qdd)
    t2, td2, tdd2 = np.zeros(9), np.zeros(9), np.zeros(9)
    t2[2], td2[2], tdd2[2] = q[0], qd[0], qdd[0]
    t2[3:5], td2[3:5], tdd2[3:5] = z2, zd2, zdd2
    tf2, _, tg2 = _newton(3, t2, td2, tdd2, 2)
    dc, dc1 = _init2(t1, t2)
    return _chaine(tf1, tf2, dc, dc1), _chaine(tg1, tg2, dc, dc1)
