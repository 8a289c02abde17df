"""The MuJoCo nominal model of an arm with n joints, in Python, from a plug-in init message:
the built-in filters' process model (src/plant/nominal.rs, ``MujocoProcess``) step for step,
so that a Python filter on an n-joint arm predicts what the built-in ``ekf`` and ``ukf`` do.

The init message of an arm with n joints (protocol version 2) carries the nominal model as
MJCF text (``config["model"]["mjcf"]``; the built-in arms live inside the harness, so there is
no file to load). This module compiles it with ``mujoco.MjModel.from_xml_string``, adds the
nominal payload to the end-effector body's mass, sets ``timestep = Ts`` and the integrator the
init names (Euler or implicitfast), and steps it as the harness does:

* x = (q1..qn, q̇1..q̇n) in the model's joint order, u = n joint torques (N m);
* f(x, u): one ``mj_step`` of Ts from the integration state of a freshly reset ``MjData``
  (``mj_setState`` of what ``mj_resetData`` leaves), with (q, q̇) = x and ctrl = u / gear on
  each joint's motor (or ``qfrc_applied`` = u when the model's actuation is disabled);
* F = ∂f/∂x by forward differences of ε = 1e-6 (``NOMINAL_FD_EPSILON``) per state entry,
  divided by the perturbation as represented ((x_j + ε) − x_j), 2n + 1 steps;
* a step MuJoCo flags (a bad qpos, qvel, qacc or ctrl warning) gives NaN.

    model = MujocoModel(config)
    x_next, F = model.propagate(x, u)      # f(x, u) over Ts and its Jacobian
    x_next = model.step(x, u)              # f(x, u) alone
    Q_dt = model.process_noise(Q, dt)      # Q over dt: Q itself at Ts, else Q dt/Ts

Needs the ``mujoco`` package (``mujoco==3.17.0``, the harness's MuJoCo version: the same
version steps to the same bits).
"""

import numpy as np

#: The forward-difference step of the Jacobian, in the state's own units (rad, rad/s).
NOMINAL_FD_EPSILON = 1e-6


class MujocoModel:
    """The nominal process model of the init message ``config`` (an arm with n joints)."""

    def __init__(self, config):
        import mujoco

        spec = config.get("model")
        if not isinstance(spec, dict) or "mjcf" not in spec:
            raise ValueError(
                "the init message has no MJCF model (config['model'] is null: the two-link arm's "
                "nominal model is the analytic one, arekf_bench.arm.ArmModel)"
            )
        self.mujoco = mujoco
        model = mujoco.MjModel.from_xml_string(spec["mjcf"])
        n = model.njnt
        if int(config.get("joints", n)) != n or model.nq != n or model.nv != n:
            raise ValueError(
                f"the MJCF has {n} joints (nq = {model.nq}, nv = {model.nv}); the init says "
                f"{config.get('joints')}: expected one hinge per joint"
            )
        ee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, spec["end_effector"])
        if ee < 0:
            raise ValueError(f"the MJCF has no body {spec['end_effector']!r} (the end effector)")
        if model.body_mass[ee] == 0.0:
            # A massless end-effector body (a flange): its inertial frame at its origin, where
            # a payload goes (arekf_bench::plant::add_end_effector_payload, line for line).
            model.body_ipos[ee] = 0.0
            model.body_iquat[ee] = [1.0, 0.0, 0.0, 0.0]
            model.body_inertia[ee] = 0.0
        model.body_mass[ee] += float(spec.get("payload", 0.0))
        self.ts = float(config["ts"])
        model.opt.timestep = self.ts
        integrators = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
        name = spec.get("integrator", "euler")
        if name not in integrators:
            raise ValueError(f"integrator {name!r}: the nominal model takes one euler or implicitfast step")
        model.opt.integrator = integrators[name]
        self.model = model
        self.n = n
        self.qpos = [int(model.jnt_qposadr[j]) for j in range(n)]
        self.dof = [int(model.jnt_dofadr[j]) for j in range(n)]
        bypass = model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ACTUATION
        self.actuator, self.gear = None, None
        if not bypass:
            self.actuator, self.gear = [], []
            for j in range(n):
                on = [
                    a
                    for a in range(model.nu)
                    if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == j
                ]
                if len(on) != 1:
                    raise ValueError(f"joint {j} has {len(on)} actuators: expected one torque motor per joint")
                self.actuator.append(on[0])
                self.gear.append(float(model.actuator_gear[on[0], 0]))
        data = mujoco.MjData(model)
        mujoco.mj_setConst(model, data)
        mujoco.mj_resetData(model, data)
        self.data = data
        self.spec = int(mujoco.mjtState.mjSTATE_INTEGRATION) & ~int(mujoco.mjtState.mjSTATE_HISTORY)
        self.initial = np.empty(mujoco.mj_stateSize(model, self.spec))
        mujoco.mj_getState(model, data, self.initial, self.spec)
        self.m = int(config.get("m", 2 * n))
        self.H = np.eye(2 * n)[: self.m]
        self._warnings = [
            int(mujoco.mjtWarning.mjWARN_BADQPOS),
            int(mujoco.mjtWarning.mjWARN_BADQVEL),
            int(mujoco.mjtWarning.mjWARN_BADQACC),
            int(mujoco.mjtWarning.mjWARN_BADCTRL),
        ]

    def process_noise(self, q, dt=None):
        """Q over dt s of Q (over one period Ts): Q itself at dt = Ts, else Q dt/Ts."""
        if dt is None or dt == self.ts:
            return q
        return q * (dt / self.ts)

    def _step(self, x, u):
        mj, m, d, n = self.mujoco, self.model, self.data, self.n
        mj.mj_setState(m, d, self.initial, self.spec)
        for k in range(n):
            d.qpos[self.qpos[k]] = x[k]
            d.qvel[self.dof[k]] = x[n + k]
        if self.actuator is None:
            for k in range(n):
                d.qfrc_applied[self.dof[k]] = u[k]
        else:
            for k in range(n):
                d.ctrl[self.actuator[k]] = u[k] / self.gear[k]
                d.qfrc_applied[self.dof[k]] = 0.0
        mj.mj_step(m, d)
        if any(d.warning[w].number != 0 for w in self._warnings):
            mj.mj_resetData(m, d)
            return None
        out = np.empty(2 * n)
        for k in range(n):
            out[k] = d.qpos[self.qpos[k]]
            out[n + k] = d.qvel[self.dof[k]]
        return out

    def _period(self, dt):
        if dt is not None and dt != self.ts:
            raise ValueError(f"a period of {dt!r} s: the nominal model steps Ts = {self.ts!r} s only")

    def step(self, x, u, dt=None):
        """f(x, u): x⁺ after one period Ts (NaN when MuJoCo cannot integrate the state)."""
        self._period(dt)
        x = np.asarray(x, dtype=float).reshape(2 * self.n)
        u = [float(v) for v in u]
        out = self._step(x, u)
        return np.full(2 * self.n, np.nan) if out is None else out

    def propagate(self, x, u, dt=None):
        """x⁺ and F = ∂x⁺/∂x by forward differences (2n + 1 steps); NaN where a step failed."""
        self._period(dt)
        nn = 2 * self.n
        x = np.asarray(x, dtype=float).reshape(nn)
        u = [float(v) for v in u]
        nan = (np.full(nn, np.nan), np.full((nn, nn), np.nan))
        x1 = self._step(x, u)
        if x1 is None:
            return nan
        f = np.empty((nn, nn))
        for j in range(nn):
            xj = x.copy()
            xj[j] += NOMINAL_FD_EPSILON
            dx = xj[j] - x[j]
            yj = self._step(xj, u)
            if yj is None:
                return nan
            f[:, j] = (yj - x1) / dx
        return x1, f
