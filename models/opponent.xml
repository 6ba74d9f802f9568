<!--
  An OV-RUF opponent: a 0.1 m radius cylinder (an F180 robot's footprint),
  driven in the plane by servos that track a commanded path.

  Joints: slide x, slide y and a passive hinge about z. The slides are measured
  from the body's home position (where ovruf/world.py attaches this file, with
  each slide's ref set to that home's coordinate), so qpos of x and y are the
  opponent's field coordinates.

  Servos, per axis: a position actuator (ctrl = target position, kp) and a
  velocity actuator (ctrl = target velocity, kv), so the force is
  kp (p* - q) + kv (v* - qdot). The velocity term does the tracking (time
  constant m / kv = 10 ms), the position term removes drift. The joint's
  actuatorfrcrange caps the sum at 60 N: the opponent pushes back when the
  robot hits it, but it can be pushed.

  The cylinder floats 0.01 m above the floor and has no joint in z: it has no
  floor contact and so no floor drag; gravity does no work on it.

  Units: metres, kilograms, seconds, radians, newtons.
-->
<mujoco model="ovruf_opponent">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="opponent">
      <!-- 60 N force cap per axis; no passive damping on the slides (the
           servos supply it). -->
      <joint type="slide" actuatorfrcrange="-60 60"/>
      <!-- Position servo: 2000 N/m. -->
      <position kp="2000" ctrlrange="-3 3"/>
      <!-- Velocity servo: 200 N s/m. -->
      <velocity kv="200" ctrlrange="-2 2"/>
      <default class="opponent_visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="opponent" pos="0 0 0.08" childclass="opponent">
      <joint name="x" axis="1 0 0"/>
      <joint name="y" axis="0 1 0"/>
      <!-- Free yaw, lightly damped (0.01 N m s/rad) so a glancing hit does
           not leave it spinning. -->
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0.01" actuatorfrcrange="0 0"/>
      <!-- Body: 0.1 m radius, 0.14 m tall (0.01 m to 0.15 m above the
           floor), 2.0 kg. -->
      <geom name="body" type="cylinder" size="0.1 0.07" mass="2.0" friction="0.5 0.005 0.0001"
        rgba="0.85 0.2 0.15 1"/>
      <geom name="lid" class="opponent_visual" type="cylinder" size="0.06 0.001" pos="0 0 0.0705"
        rgba="1 0.9 0.9 1"/>
    </body>
  </worldbody>

  <actuator>
    <position name="x_pos" joint="x" class="opponent"/>
    <velocity name="x_vel" joint="x" class="opponent"/>
    <position name="y_pos" joint="y" class="opponent"/>
    <velocity name="y_vel" joint="y" class="opponent"/>
  </actuator>
</mujoco>
