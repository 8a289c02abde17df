<!--
  A realistic true plant for arekf-bench: the Table I arm with what a real arm has and the
  textbook model does not. Built into the binary as `two_link_realistic`
  (plant.model = "two_link_realistic" resolves from any folder; scenarios/realistic.toml uses it).

  Same conventions as models/two_link.xml: the arm moves in the x–z plane, gravity
  (0, 0, −9.81) m/s², both hinge axes (0, −1, 0) (a positive angle lifts the arm), q1 is link 1's
  angle from the horizontal, q2 link 2's angle relative to link 1, each link's centre of mass at
  (l_ci, 0, 0) in its body frame, link 2's body at (l1, 0, 0) in link 1's frame.

  Inertials are Table I's, stated explicitly: m = 1.0 kg, centre of mass 0.25 m along the link,
  I = 0.25 kg m² about the centre of mass. The capsules are visual only (mass 0, no contacts):
  a 1 kg capsule's own inertia (~0.02 kg m²) would be a 12x inertia error that drowns every
  other effect below.

  What the analytic model of the estimators and the controller does not have:
  - rotor inertia reflected to each joint: armature 0.01 kg m²;
  - viscous joint damping 0.1 N m s/rad and dry (Coulomb) friction 0.2 N m (frictionloss);
  - motors with a first-order lag of 10 ms (activation dynamics: d(act)/dt = (ctrl − act)/0.01 s,
    torque = act) and torque saturation at ±20 N m;
  - soft joint limits at ±3 rad, beyond the reference's ±1 rad.
  ctrl is the torque the controller commands; the joint receives the lagged, saturated torque.
  So run, sweep and check accept this model only with plant.actuators = "as-modelled".
-->
<mujoco model="two_link_arm_realistic">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 -1 0" pos="0 0 0" armature="0.01" damping="0.1"
           frictionloss="0.2" range="-3 3"/>
    <geom type="capsule" size="0.02" mass="0" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="q1"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
      <geom name="link1_geom" fromto="0 0 0 0.5 0 0"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2"/>
        <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
        <geom name="link2_geom" fromto="0 0 0 0.5 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="u1" joint="q1" gear="1" gainprm="1" dyntype="filter" dynprm="0.01"
             forcerange="-20 20"/>
    <general name="u2" joint="q2" gear="1" gainprm="1" dyntype="filter" dynprm="0.01"
             forcerange="-20 20"/>
  </actuator>
</mujoco>
