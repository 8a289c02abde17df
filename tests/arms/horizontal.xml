<!-- A horizontal arm in the RL-benchmark style: axis (0, 0, 1), gravity normal to the plane
     (g = 0 in it), inertia from capsule geoms, armature 1 and damping 1 by default. -->
<mujoco model="horizontal">
  <compiler angle="radian" inertiafromgeom="true" autolimits="true"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint armature="1" damping="1"/>
    <geom contype="0" conaffinity="0" density="1000"/>
  </default>
  <worldbody>
    <body name="body0" pos="0 0 0.01">
      <joint name="joint0" type="hinge" axis="0 0 1"/>
      <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="a0" joint="joint0"/>
    <motor name="a1" joint="joint1"/>
  </actuator>
</mujoco>
