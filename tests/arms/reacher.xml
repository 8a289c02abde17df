<!-- The second real-arm case of issue 18, written here in the style of a widely used RL
     benchmark's two-link reacher: a horizontal arm (axis (0, 0, 1), gravity normal to the plane),
     a fixed root geom on the world, inertia from capsule geoms (density 1000), a fingertip body
     on link 2 carrying mass, armature 1 and damping 1 by default, joint 2 limited to +-3 rad, a
     target body beside the arm with two slide joints (refs 0.1 and -0.1, limited), motors with
     gear 200 and ctrlrange +-1, and a 10 ms timestep. -->
<mujoco model="reacher">
  <compiler angle="radian" inertiafromgeom="true" autolimits="true"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1"/>
    <geom contype="0" conaffinity="0" density="1000"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="1 1 10"/>
    <geom name="root" type="cylinder" fromto="0 0 0 0 0 0.02" size="0.011"/>
    <body name="body0" pos="0 0 0.01">
      <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
      <joint name="joint0" type="hinge" axis="0 0 1"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3.0 3.0"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
        <body name="fingertip" pos="0.11 0 0">
          <geom name="fingertip" type="sphere" size="0.01"/>
        </body>
      </body>
    </body>
    <body name="target" pos="0.1 -0.1 0.01">
      <joint name="target_x" type="slide" axis="1 0 0" armature="0" damping="0" range="-0.27 0.27" ref="0.1"/>
      <joint name="target_y" type="slide" axis="0 1 0" armature="0" damping="0" range="-0.27 0.27" ref="-0.1"/>
      <geom name="target" type="sphere" size="0.009"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="a0" joint="joint0" gear="200" ctrlrange="-1 1"/>
    <motor name="a1" joint="joint1" gear="200" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
