<!--
  The default OV-RUF robot: a two-wheeled differential-drive robot in the
  RoboCup F180 size class (0.1 m radius, 0.135 m tall, 2.0 kg).

  Frame: the body "robot" has its origin on the wheel axle, midway between the
  wheels, 0.03 m (the wheel radius) above the floor; +x is forward, +z up, and
  the left wheel is at +y. Both wheel axes point along +y, so a positive wheel
  torque drives the robot forward.

  ovruf/robot.py reads this file as any custom robot: it keeps the body
  "robot", drops this file's actuators and sensors and adds its own, with the
  same names. They are here so that the file also runs on its own.

  Units: metres, kilograms, seconds, radians, newtons, newton-metres.
-->
<mujoco model="ovruf_robot">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="robot">
      <default class="wheel">
        <!-- Wheel motor: 0.15 N m stall torque at the wheel (after the
             gearbox), enough for 2 * 0.15 / 0.03 = 10 N, 5 m/s^2 at 2 kg;
             viscous loss 0.002 N m s/rad (c_w, read by the controller), so
             the top speed is 0.15 * 0.03 / 0.002 = 2.25 m/s, well above the
             0.7 m/s the protocol needs; 2e-5 kg m^2 of reflected rotor
             inertia. -->
        <joint type="hinge" axis="0 1 0" damping="0.002" armature="2e-5"
          actuatorfrcrange="-0.15 0.15"/>
        <!-- Rubber tyre: 0.03 m radius, 0.012 m wide, 0.05 kg, friction 1.
             It touches the floor through the ellipsoid of class "tread":
             this cylinder carries the mass and the look and does not
             collide. -->
        <geom type="cylinder" size="0.03 0.006" euler="1.5707963 0 0" mass="0.05"
          contype="0" conaffinity="0" group="2" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="tread">
        <!-- The tyre's contact: an ellipsoid of the tyre's radius and width,
             which meets a plane at one point under the axle. A cylinder meets
             it at two, one per edge of the tread: they fight each other when
             the robot turns (the contact scrubs), and MuJoCo pays for the
             extra contact and the slip every step (about 16 % of a trial's
             physics time). Massless: the cylinder above has the inertia. -->
        <geom type="ellipsoid" size="0.03 0.006 0.03" mass="0"
          friction="1 0.005 0.0001" group="3" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="caster">
        <!-- Ball caster: 0.01 m radius, 0.01 kg, frictionless (condim 1) and
             winning the contact parameters against the floor (priority 1). -->
        <geom type="sphere" size="0.01" mass="0.01" condim="1" priority="1"
          rgba="0.7 0.7 0.7 1"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
      <motor ctrlrange="-0.15 0.15"/>
    </default>
  </default>

  <worldbody>
    <body name="robot" pos="0 0 0.03" childclass="robot">
      <freejoint name="root"/>
      <!-- Chassis: a 0.1 m radius cylinder from 0.045 m to 0.135 m above the
           floor, 1.88 kg (battery, electronics, motors). -->
      <geom name="chassis" type="cylinder" size="0.1 0.045" pos="0 0 0.06" mass="1.88"
        rgba="0.1 0.35 0.8 1"/>
      <!-- Casters 0.07 m ahead of and behind the axle, touching the floor. -->
      <geom name="caster_front" class="caster" pos="0.07 0 -0.02"/>
      <geom name="caster_rear" class="caster" pos="-0.07 0 -0.02"/>
      <!-- Heading marker on the lid. -->
      <geom name="nose" class="visual" type="box" size="0.04 0.008 0.002" pos="0.05 0 0.1355"
        rgba="1 0.85 0.1 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- Wheels 0.075 m either side of the centre: track width 0.15 m. -->
      <body name="left_wheel" pos="0 0.075 0">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_tyre" class="wheel"/>
        <geom name="left_tread" class="tread"/>
      </body>
      <body name="right_wheel" pos="0 -0.075 0">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_tyre" class="wheel"/>
        <geom name="right_tread" class="tread"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left" joint="left_wheel" class="robot"/>
    <motor name="right" joint="right_wheel" class="robot"/>
  </actuator>

  <sensor>
    <framepos name="position" objtype="site" objname="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
    <velocimeter name="velocity" site="imu"/>
    <gyro name="gyro" site="imu"/>
    <jointvel name="left_speed" joint="left_wheel"/>
    <jointvel name="right_speed" joint="right_wheel"/>
  </sensor>
</mujoco>
