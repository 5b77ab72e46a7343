<!-- A gantry crane: a trolley on a rail under a position servo, a payload on a cable.

Joints: trolley (slide along x, m), swing (hinge about y at the trolley, rad), hoist (slide
along the cable, m: its position IS the cable length, 0.5 to 2 m). Actuators: trolley_servo
(position servo on the trolley) and hoist_servo (a stiff position servo on the cable: send it
a new length to hoist). The payload hangs 1 m below the trolley at rest (keyframe "home").
The swing of a point mass on a cable of length L is close to sqrt(g / L) rad/s at small
angles (3.13 rad/s at 1 m) and slower at large ones; the servo's compliance couples it with
the trolley, so the closed loop's swing mode is the one to measure, not this formula.
-->
<mujoco model="crane">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <geom name="rail" type="box" size="5 0.05 0.02" pos="0 0 0.05" rgba="0.5 0.5 0.5 1"
          contype="0" conaffinity="0"/>
    <body name="trolley" pos="0 0 0">
      <joint name="trolley" type="slide" axis="1 0 0" range="-4 4" damping="0"/>
      <geom name="trolley" type="box" size="0.15 0.1 0.05" mass="10" contype="0" conaffinity="0"/>
      <body name="cable" pos="0 0 0">
        <joint name="swing" type="hinge" axis="0 1 0" damping="0.2"/>
        <geom name="cable" type="cylinder" fromto="0 0 0 0 0 -0.4" size="0.005" mass="0.01"
              contype="0" conaffinity="0"/>
        <body name="payload" pos="0 0 -1">
          <joint name="hoist" type="slide" axis="0 0 -1" ref="1" range="0.4 2.5"/>
          <geom name="payload" type="sphere" size="0.08" mass="5" contype="0" conaffinity="0"/>
          <site name="payload" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="trolley_servo" joint="trolley" kp="4000" kv="600" forcerange="-400 400"
              forcelimited="true"/>
    <position name="hoist_servo" joint="hoist" kp="200000" kv="6000"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 1" ctrl="0 1"/>
  </keyframe>
</mujoco>
