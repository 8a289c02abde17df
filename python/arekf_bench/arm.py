"""The planar elbow arm of arekf-bench (Table I dynamics) in numpy, parameterised by a plug-in
init message: the same formulas, in the same order, as the Rust model (arm.rs, process.rs),
so that a Python filter predicts what the built-in filters predict, to round-off.

An arm drawn in its own frames adds the init keys lc1_perp, lc2_perp (centre of mass across
each link line, m), gravity_angle (rad from link 1's line), offset and sign (per joint: the link
angle is theta_i = sign_i (q_i - offset_i)); absent, they are Table I's (0, 0, -pi/2, [0, 0],
[1, 1]), and Table I's form runs the Table I expressions.

    arm = ArmModel(config)
    x_next, F = arm.propagate(x, u)      # f(x, u) over Ts and its Jacobian
    x_next, F = arm.propagate(x, u, dt)  # ... over dt s
    x_next = arm.step(x, u)              # f(x, u) alone
    Q_dt = arm.process_noise(Q, dt)      # Q over dt: Q itself at Ts, else Q dt/Ts
    xdot = arm.derivative(x, tau)        # continuous dynamics
"""

import math

import numpy as np


class ArmModel:
    def __init__(self, config):
        n = config["nominal"]
        self.m1, self.m2 = n["m1"], n["m2"]
        self.i1, self.i2 = n["I1"], n["I2"]
        self.l1, self.lc1, self.lc2 = n["l1"], n["lc1"], n["lc2"]
        self.g = n["g"]
        self.lc1_perp = n.get("lc1_perp", 0.0)
        self.lc2_perp = n.get("lc2_perp", 0.0)
        self.gravity_angle = n.get("gravity_angle", -math.pi / 2)
        self.offset = list(n.get("offset", [0.0, 0.0]))
        self.sign = list(n.get("sign", [1.0, 1.0]))
        self.table_form = (
            self.lc1_perp == 0.0
            and self.lc2_perp == 0.0
            and self.gravity_angle == -math.pi / 2
            and self.offset == [0.0, 0.0]
            and self.sign == [1.0, 1.0]
        )
        self.damping = list(n["damping"])
        self.armature = list(n["armature"])
        self.ts = config["ts"]
        self.discretization = config.get("discretization", "euler")
        self.m = int(config.get("m", 4))
        self.H = np.eye(4)[: self.m]

    def _trig(self, q1, q2):
        if not self.table_form:
            # psi1: link 1's angle from the in-plane horizontal; theta2: the relative link angle.
            t1 = self.sign[0] * (q1 - self.offset[0])
            q2 = self.sign[1] * (q2 - self.offset[1])
            q1 = t1 - self.gravity_angle - math.pi / 2
        return math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2), math.sin(q1 + q2), math.cos(q1 + q2)

    def _general(self, t, w1, w2):
        """D, C q-dot + G and the terms of the Jacobian for an arm in its own frames."""
        s1, c1, s2, c2, s12, c12 = t
        m1, m2, l1, lc1, lc2, p1, p2, g = (
            self.m1, self.m2, self.l1, self.lc1, self.lc2, self.lc1_perp, self.lc2_perp, self.g)
        sg1, sg2 = self.sign
        sg12 = sg1 * sg2
        r1 = lc1 * lc1 + p1 * p1
        r2 = lc2 * lc2 + p2 * p2
        k = lc2 * c2 - p2 * s2
        d11 = m1 * r1 + m2 * (l1 * l1 + r2 + 2.0 * l1 * k) + self.i1 + self.i2 + self.armature[0]
        d12 = (m2 * (r2 + l1 * k) + self.i2) * sg12
        d22 = m2 * r2 + self.i2 + self.armature[1]
        h = -m2 * l1 * (lc2 * s2 + p2 * c2)
        dh = -m2 * l1 * (lc2 * c2 - p2 * s2)
        v1, v2 = sg1 * w1, sg2 * w2
        cq0 = (h * v2) * w1 + (h * (v1 + v2) * sg12) * w2
        cq1 = (-h * v1 * sg12) * w1 + 0.0 * w2
        gg2 = m2 * g * (lc2 * c12 - p2 * s12)
        gg1 = (m1 * lc1 + m2 * l1) * g * c1 - m1 * p1 * g * s1 + gg2
        return (d11, d12, d22), (cq0 + sg1 * gg1, cq1 + sg2 * gg2), (h, dh, v1, v2)

    def _mass(self, c2):
        d11 = (
            self.m1 * self.lc1 * self.lc1
            + self.m2 * (self.l1 * self.l1 + self.lc2 * self.lc2 + 2.0 * self.l1 * self.lc2 * c2)
            + self.i1
            + self.i2
            + self.armature[0]
        )
        d12 = self.m2 * (self.lc2 * self.lc2 + self.l1 * self.lc2 * c2) + self.i2
        d22 = self.m2 * self.lc2 * self.lc2 + self.i2 + self.armature[1]
        return d11, d12, d22

    @staticmethod
    def _solve2(d11, d12, d22, b0, b1):
        det = d11 * d22 - d12 * d12
        return (d22 * b0 - d12 * b1) / det, (d11 * b1 - d12 * b0) / det

    def _ddq(self, t, w1, w2, tau):
        if not self.table_form:
            (d11, d12, d22), (b0, b1), _ = self._general(t, w1, w2)
            r0 = tau[0] - b0 + (-self.damping[0] * w1)
            r1 = tau[1] - b1 + (-self.damping[1] * w2)
            return (d11, d12, d22), self._solve2(d11, d12, d22, r0, r1)
        s1, c1, s2, c2, s12, c12 = t
        d11, d12, d22 = self._mass(c2)
        h = -self.m2 * self.l1 * self.lc2 * s2
        g2 = self.m2 * self.lc2 * self.g * c12
        g1 = (self.m1 * self.lc1 + self.m2 * self.l1) * self.g * c1 + g2
        # C q̇ with C = [[h w2, h (w1 + w2)], [-h w1, 0]], then + G
        b0 = (h * w2) * w1 + (h * (w1 + w2)) * w2 + g1
        b1 = (-h * w1) * w1 + 0.0 * w2 + g2
        r0 = tau[0] - b0 + (-self.damping[0] * w1)
        r1 = tau[1] - b1 + (-self.damping[1] * w2)
        return (d11, d12, d22), self._solve2(d11, d12, d22, r0, r1)

    def derivative(self, x, tau):
        q1, q2, w1, w2 = (float(v) for v in x)
        _, (a1, a2) = self._ddq(self._trig(q1, q2), w1, w2, tau)
        return np.array([w1, w2, a1, a2])

    def derivative_and_jacobian(self, x, tau):
        q1, q2, w1, w2 = (float(v) for v in x)
        t = self._trig(q1, q2)
        s1, c1, s2, c2, s12, c12 = t
        (d11, d12, d22), (a1, a2) = self._ddq(t, w1, w2, tau)
        if not self.table_form:
            return self._general_jacobian(t, w1, w2, (d11, d12, d22), (a1, a2))
        h = -self.m2 * self.l1 * self.lc2 * s2
        dh = -self.m2 * self.l1 * self.lc2 * c2
        gs = self.m2 * self.lc2 * self.g * s12
        dq1 = ((self.m1 * self.lc1 + self.m2 * self.l1) * self.g * s1 + gs, gs)
        # ∂b/∂q2 = (-dh (2 w1 w2 + w2²) + gs, dh w1² + gs) - [[2h, h], [h, 0]] q̈
        dq2 = (
            (-dh * (2.0 * w1 * w2 + w2 * w2) + gs) - (2.0 * h * a1 + h * a2),
            (dh * w1 * w1 + gs) - (h * a1 + 0.0 * a2),
        )
        dw1 = (-2.0 * h * w2 - self.damping[0], 2.0 * h * w1)
        dw2 = (-2.0 * h * (w1 + w2), -self.damping[1])
        cols = [self._solve2(d11, d12, d22, *b) for b in (dq1, dq2, dw1, dw2)]
        a = np.zeros((4, 4))
        a[0, 2] = 1.0
        a[1, 3] = 1.0
        for j, c in enumerate(cols):
            a[2, j], a[3, j] = c
        return np.array([w1, w2, a1, a2]), a

    def _general_jacobian(self, t, w1, w2, d, ddq):
        s1, c1, s2, c2, s12, c12 = t
        (d11, d12, d22), (a1, a2) = d, ddq
        _, _, (h, dh, v1, v2) = self._general(t, w1, w2)
        m1, m2, l1, lc1, lc2, p1, p2, g = (
            self.m1, self.m2, self.l1, self.lc1, self.lc2, self.lc1_perp, self.lc2_perp, self.g)
        sg1, sg2 = self.sign
        sg12 = sg1 * sg2
        # C q-dot = S h(theta2) (2 v1 v2 + v2^2, -v1^2) with v = S q-dot.
        dc_dq2 = (sg1 * dh * (2.0 * v1 * v2 + v2 * v2) * sg2, -sg2 * dh * v1 * v1 * sg2)
        gs = m2 * g * (lc2 * s12 + p2 * c12)
        gq1 = (m1 * lc1 + m2 * l1) * g * s1 + m1 * p1 * g * c1 + gs
        dq1 = (sg1 * gq1 * sg1, sg2 * gs * sg1)
        dg2 = (sg1 * gs * sg2, sg2 * gs * sg2)
        # dD/dq2 = [[2 h s2, h s2 s12], [h s2 s12, 0]]
        e11, e12 = 2.0 * h * sg2, h * sg2 * sg12
        dq2 = (
            -dc_dq2[0] + dg2[0] - (e11 * a1 + e12 * a2),
            -dc_dq2[1] + dg2[1] - (e12 * a1 + 0.0 * a2),
        )
        # d(C q-dot)/d(q-dot) = [[2 h v2, 2 h (v1 + v2) s12], [-2 h v1 s12, 0]]
        j00, j01, j10, j11 = 2.0 * h * v2, 2.0 * h * (v1 + v2) * sg12, -2.0 * h * v1 * sg12, 0.0
        dw1 = (-j00 - self.damping[0], -j10)
        dw2 = (-j01, -j11 - self.damping[1])
        cols = [self._solve2(d11, d12, d22, *b) for b in (dq1, dq2, dw1, dw2)]
        a = np.zeros((4, 4))
        a[0, 2] = 1.0
        a[1, 3] = 1.0
        for j, c in enumerate(cols):
            a[2, j], a[3, j] = c
        return np.array([w1, w2, a1, a2]), a

    def process_noise(self, q, dt=None):
        """The process-noise covariance over dt s of Q (over one period Ts): Q itself at dt = Ts,
        else Q dt/Ts, as the built-in filters (docs/estimators.md)."""
        if dt is None or dt == self.ts:
            return q
        return q * (dt / self.ts)

    def step(self, x, u, dt=None):
        x = np.asarray(x, dtype=float).reshape(4)
        h = self.ts if dt is None else dt
        if self.discretization == "rk4":
            k1 = self.derivative(x, u)
            k2 = self.derivative(x + k1 * (0.5 * h), u)
            k3 = self.derivative(x + k2 * (0.5 * h), u)
            k4 = self.derivative(x + k3 * h, u)
            return x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
        xn = x + self.derivative(x, u) * h
        if self.discretization == "semi-implicit":
            # The velocity first, then the position with the new velocity (MuJoCo's Euler).
            xn[:2] = x[:2] + xn[2:] * h
        return xn

    def propagate(self, x, u, dt=None):
        x = np.asarray(x, dtype=float).reshape(4)
        h = self.ts if dt is None else dt
        eye = np.eye(4)
        if self.discretization == "rk4":
            k1, j1 = self.derivative_and_jacobian(x, u)
            k2, a2 = self.derivative_and_jacobian(x + k1 * (0.5 * h), u)
            j2 = a2 @ (eye + j1 * (0.5 * h))
            k3, a3 = self.derivative_and_jacobian(x + k2 * (0.5 * h), u)
            j3 = a3 @ (eye + j2 * (0.5 * h))
            k4, a4 = self.derivative_and_jacobian(x + k3 * h, u)
            j4 = a4 @ (eye + j3 * h)
            return x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0), eye + (j1 + (j2 + j3) * 2.0 + j4) * (h / 6.0)
        xdot, a = self.derivative_and_jacobian(x, u)
        xn, f = x + xdot * h, eye + a * h
        if self.discretization == "semi-implicit":
            # q+ = q + h qdot+: the position rows are e_i + h (the velocity rows of F).
            xn[:2] = x[:2] + xn[2:] * h
            f[:2, :] = eye[:2, :] + f[2:, :] * h
        return xn, f
