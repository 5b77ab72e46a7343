<!-- A two-joint horizontal arm (SCARA-like) with a payload hanging from its tip on a cable.

Joints: shoulder and elbow (hinges about z, rad), driven by the motors shoulder_motor and
elbow_motor (torque, N m: the command interface is effort, so a trajectory follower closes
the loop); cable_x and cable_y (hinges at the tip: the payload swings in both directions).
The cable is 0.8 m long (a pendulum of about sqrt(9.81 / 0.8) = 3.5 rad/s on a rigid tip);
the arm's finite stiffness under its controller couples the swing with the arm, and the
coupling changes with the elbow angle.
-->
<mujoco model="arm">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <geom name="column" type="cylinder" fromto="0 0 0 0 0 1.5" size="0.05" contype="0"
          conaffinity="0"/>
    <body name="upper" pos="0 0 1.5">
      <joint name="shoulder" type="hinge" axis="0 0 1" damping="0.5" armature="0.05"/>
      <geom name="upper" type="capsule" fromto="0 0 0 0.6 0 0" size="0.04" mass="4"
            contype="0" conaffinity="0"/>
      <body name="fore" pos="0.6 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" damping="0.3" armature="0.02"/>
        <geom name="fore" type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="2"
              contype="0" conaffinity="0"/>
        <body name="cable" pos="0.5 0 0">
          <joint name="cable_x" type="hinge" axis="1 0 0" damping="0.02"/>
          <joint name="cable_y" type="hinge" axis="0 1 0" damping="0.02"/>
          <geom name="cable" type="cylinder" fromto="0 0 0 0 0 -0.8" size="0.004" mass="0.01"
                contype="0" conaffinity="0"/>
          <body name="payload" pos="0 0 -0.8">
            <geom name="payload" type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="1" ctrlrange="-300 300"
           ctrllimited="true"/>
    <motor name="elbow_motor" joint="elbow" gear="1" ctrlrange="-200 200" ctrllimited="true"/>
  </actuator>
</mujoco>
