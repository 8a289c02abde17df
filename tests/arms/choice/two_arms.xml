<!-- Two actuated two-hinge arms side by side: two candidate chains, so the arm must be named
     (plant.joints). The left arm is declared first, so the right arm's joints sit at qpos[2],
     qpos[3]; the right arm differs from Table I (m2 = 1.3 kg, l1 = 0.4 m, lc2 = 0.2 m, I2 = 0.1
     kg m^2) so that which arm was read shows in its parameters. -->
<mujoco model="two_arms">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="l_link1" pos="0 0.5 0">
      <joint name="l_shoulder" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <body name="l_link2" pos="0.5 0 0">
        <joint name="l_elbow" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      </body>
    </body>
    <body name="r_link1" pos="0 -0.5 0">
      <joint name="r_shoulder" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.2 0 0" mass="1.0" diaginertia="0.2 0.2 0.2"/>
      <body name="r_link2" pos="0.4 0 0">
        <joint name="r_elbow" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.2 0 0" mass="1.3" diaginertia="0.1 0.1 0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="l_u1" joint="l_shoulder"/>
    <motor name="l_u2" joint="l_elbow"/>
    <motor name="r_u1" joint="r_shoulder"/>
    <motor name="r_u2" joint="r_elbow"/>
  </actuator>
</mujoco>
