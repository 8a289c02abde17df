"""The planar elbow arm of arekf-bench (Table I dynamics) in numpy, parameterised by a plug-in
init message: the same formulas, in the same order, as the Rust model (arm.rs, process.rs),
so that a Python filter predicts what the built-in filters predict, to round-off.

    arm = ArmModel(config)
    x_next, F = arm.propagate(x, u)      # f(x, u) over Ts and its Jacobian
    x_next = arm.step(x, u)              # f(x, u) alone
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
        self.damping = list(n["damping"])
        self.armature = list(n["armature"])
        self.ts = config["ts"]
        self.discretization = config.get("discretization", "euler")
        self.m = int(config.get("m", 4))
        self.H = np.eye(4)[: self.m]

    def _trig(self, q1, q2):
        return math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2), math.sin(q1 + q2), math.cos(q1 + q2)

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

    def step(self, x, u):
        x = np.asarray(x, dtype=float).reshape(4)
        h = self.ts
        if self.discretization == "rk4":
            k1 = self.derivative(x, u)
            k2 = self.derivative(x + k1 * (0.5 * h), u)
            k3 = self.derivative(x + k2 * (0.5 * h), u)
            k4 = self.derivative(x + k3 * h, u)
            return x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
        return x + self.derivative(x, u) * h

    def propagate(self, x, u):
        x = np.asarray(x, dtype=float).reshape(4)
        h = self.ts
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
        return x + xdot * h, eye + a * h
