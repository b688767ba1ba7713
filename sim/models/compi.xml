<!--
  COMPI, the DFKI's 6-DOF arm, throwing a ball: the set-up of the ACES paper's
  experiment (Metzen 2015, section 4), for MuJoCo 2.2.2.

  What is public and used as is: the kinematic chain (all angles 0 = arm
  straight up; joint 1 yaw at the mount, joint 2 pitch 0.158 m above it,
  joint 3 pitch 0.28 m further, joint 4 roll along the forearm at the same
  point, joint 5 pitch 0.34 m further, joint 6 roll 0.346 m further, tool
  point 0.05 m beyond), the arm base 0.8 m above the ground, 1 ms Euler
  steps, and a 0.3 kg ball of radius 0.03 m held at the tool point.

  Approximations (COMPI's masses, inertias, gains and real limits are not
  public; these are the values of a model that was tried and throws well):
  - link masses 2.0, 2.5, 1.0, 2.0, 1.2, 0.4 kg, base to tip, each spread
    over a capsule along its link (inertia from that geometry);
  - armature (reflected motor inertia) 0.3, 0.3, 0.2, 0.1, 0.1, 0.05 kg m²,
    joint damping 0.5 N m s/rad on every joint; the armature also keeps the
    stiff servos stable under explicit Euler at 1 ms;
  - per joint a position servo (kp 3000, 5000, 3000, 1000, 1000, 300 N m/rad)
    and a velocity servo (kv 150, 250, 150, 40, 40, 10 N m s/rad), each fed
    by the controller with the DMP's desired position and velocity; force
    limits on the position servos (250, 400, 250, 80, 80, 25 N m), above what
    the throws in the parameter box ask for, so they only catch faults;
  - joint limits wide enough for the throws with margin (yaw ±2.0, pitch
    ±1.5, roll ±π rad), not COMPI's real ones;
  - the hand is a weld between ball and last link (released by switching
    it off), stiffened (solref 4 ms) so that the ball lags the hand by
    millimetres only; no gripper geometry;
  - contacts are disabled: nothing in a throw touches anything before the
    ball reaches the ground, and the environment detects landing as the
    ball's centre crossing the height of its radius.
-->
<mujoco model="compi">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <!-- Fixed buffer sizes: one weld (6 rows) and at most 6 joint limits. -->
  <size njmax="32" nconmax="4"/>

  <default>
    <joint damping="0.5" limited="true"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.75 0.75 0.8 1"/>
  </default>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1"/>
    <geom name="ground" type="plane" size="6 6 0.1" rgba="0.4 0.5 0.4 1"/>
    <geom name="pedestal" type="cylinder" fromto="0 0 0 0 0 0.8" size="0.06"
          rgba="0.3 0.3 0.3 1"/>

    <body name="link1" pos="0 0 0.8">
      <joint name="j1" type="hinge" axis="0 0 1" range="-2.0 2.0" armature="0.3"/>
      <geom fromto="0 0 0 0 0 0.158" size="0.06" mass="2.0"/>
      <body name="link2" pos="0 0 0.158">
        <joint name="j2" type="hinge" axis="0 1 0" range="-1.5 1.5" armature="0.3"/>
        <geom fromto="0 0 0 0 0 0.28" size="0.05" mass="2.5"/>
        <body name="link3" pos="0 0 0.28">
          <joint name="j3" type="hinge" axis="0 1 0" range="-1.5 1.5" armature="0.2"/>
          <!-- The elbow housing: joints 3 and 4 share this point. -->
          <geom type="sphere" size="0.05" mass="1.0"/>
          <body name="link4" pos="0 0 0">
            <joint name="j4" type="hinge" axis="0 0 1" range="-3.14159 3.14159"
                   armature="0.1"/>
            <geom fromto="0 0 0 0 0 0.34" size="0.045" mass="2.0"/>
            <body name="link5" pos="0 0 0.34">
              <joint name="j5" type="hinge" axis="0 1 0" range="-1.5 1.5"
                     armature="0.1"/>
              <geom fromto="0 0 0 0 0 0.346" size="0.04" mass="1.2"/>
              <body name="link6" pos="0 0 0.346">
                <joint name="j6" type="hinge" axis="0 0 1" range="-3.14159 3.14159"
                       armature="0.05"/>
                <geom fromto="0 0 0 0 0 0.05" size="0.035" mass="0.4"/>
                <site name="tool" pos="0 0 0.05" size="0.01"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- Free, at the tool point of the reference pose; the weld holds it
         there (relative pose taken from that reference pose). -->
    <body name="ball" pos="0 0 1.974">
      <freejoint name="ball"/>
      <geom type="sphere" size="0.03" mass="0.3" rgba="0.9 0.3 0.2 1"/>
    </body>
  </worldbody>

  <equality>
    <weld name="grip" body1="ball" body2="link6" solref="0.004 1"/>
  </equality>

  <!-- Controls 0-5: desired joint positions; 6-11: desired velocities. -->
  <actuator>
    <position name="p1" joint="j1" kp="3000" forcerange="-250 250"/>
    <position name="p2" joint="j2" kp="5000" forcerange="-400 400"/>
    <position name="p3" joint="j3" kp="3000" forcerange="-250 250"/>
    <position name="p4" joint="j4" kp="1000" forcerange="-80 80"/>
    <position name="p5" joint="j5" kp="1000" forcerange="-80 80"/>
    <position name="p6" joint="j6" kp="300" forcerange="-25 25"/>
    <velocity name="v1" joint="j1" kv="150"/>
    <velocity name="v2" joint="j2" kv="250"/>
    <velocity name="v3" joint="j3" kv="150"/>
    <velocity name="v4" joint="j4" kv="40"/>
    <velocity name="v5" joint="j5" kv="40"/>
    <velocity name="v6" joint="j6" kv="10"/>
  </actuator>
</mujoco>
