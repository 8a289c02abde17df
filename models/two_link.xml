<!--
  The planar elbow arm of the seed paper's Table I, the true plant of arekf-bench.

  Conventions (docs/conventions.md; every part of the project uses them):
  - The arm moves in the x–z plane; gravity is (0, 0, −9.81) m/s².
  - Both hinge axes are (0, −1, 0), so a positive angle rotates +x towards +z and
    lifts the arm against gravity.
  - q1 is link 1's angle from the horizontal (+x); q2 is link 2's angle relative to link 1.
  - Each link's centre of mass is at (l_ci, 0, 0) in its body frame; link 2's body sits at
    (l1, 0, 0) in link 1's frame. Masses and inertias are explicit (<inertial>); geoms are
    visual only (mass 0, no contacts), so the analytic model's D(q), C(q, q̇), G(q) match
    MuJoCo's mass matrix and bias force to round-off.
  - Table I: m1 = m2 = 1.0 kg, I1 = I2 = 0.25 kg m² about the COM (perpendicular to the
    plane, here the body y axis), l1 = l2 = 0.5 m, lc1 = lc2 = 0.25 m.
  - Two motor actuators, gear 1, unlimited. RK4, timestep 1 ms. No damping, friction or
    armature: those are the scenario's mismatch knobs (plant.damping, plant.frictionloss,
    plant.armature; docs/scenarios.md).
-->
<mujoco model="two_link_arm">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="q1" type="hinge" axis="0 -1 0" pos="0 0 0"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <geom name="link1_geom" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" mass="0"
            contype="0" conaffinity="0"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0" pos="0 0 0"/>
        <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
        <geom name="link2_geom" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" mass="0"
              contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u1" joint="q1" gear="1"/>
    <motor name="u2" joint="q2" gear="1"/>
  </actuator>
</mujoco>
