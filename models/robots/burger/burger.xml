<!--
  A robot of the ROBOTIS TurtleBot3 Burger's size: 0.033 m wheels on a
  0.16 m track, 1.0 kg, a 0.14 m square body that sits mostly behind the
  axle, a laser scanner on top and one ball caster at the back.

  Published figures it is built from (units as published):
  - ROBOTIS, turtlebot3_description/urdf/turtlebot3_burger.urdf
    (github.com/ROBOTIS-GIT/turtlebot3): wheels of radius 0.033 m and
    length 0.018 m at y = +-0.080 m, 0.0285 kg each; the body's collision
    box 0.140 x 0.140 x 0.143 m centred 0.032 m behind the axle and 0.080 m
    above the floor, 0.8257 kg; the caster 0.081 m behind the axle,
    0.005 kg; the LDS scanner a 0.055 m radius, 0.0315 m tall cylinder
    0.017 m behind the axle, 0.114 kg. Together 1.0017 kg.
  - ROBOTIS TurtleBot3 e-manual, specifications: 138 x 178 x 192 mm,
    1 kg, top speed 0.22 m/s, wheels driven by Dynamixel XL430-W250.

  What is not the Burger's: the drive. The XL430 (1.4 N m stall, 57 rpm)
  moves the Burger at 0.22 m/s at most, and the protocol needs 0.7 m/s, so
  the wheels get a faster motor (below). The URDF's base inertia tensor is
  not used either: the body is a uniform box of the URDF's size and mass.

  Frame: the body "burger" has its origin on the wheel axle, midway between
  the wheels, 0.033 m (the wheel radius) above the floor; +x is forward, +z
  up, the left wheel is at +y and both wheel axes point along +y, so a
  positive wheel torque drives the robot forward. As the URDF's base_link,
  the robot turns about this point, not about its body's centre.

  Units: metres, kilograms, seconds, radians, newtons, newton-metres.
-->
<mujoco model="ovruf_burger">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="burger">
      <default class="wheel">
        <!-- Wheel torque: the trials command torque (a current-controlled
             driver), capped at 0.025 N m: 2 x 0.025 / 0.033 = 1.5 N,
             1.5 m/s^2 at 1 kg at rest, 1.0 m/s^2 left at 0.7 m/s. The cap
             is for the trials' speed loop, a PI that overshoots its
             setpoint when it has torque to spare (at 0.035 N m this robot
             reached 0.737 m/s in protocol trials, at 0.025 N m 0.723 m/s;
             100 seeds, six methods), and it keeps the robot on its caster:
             the caster is behind the axle, the centre of mass 0.029 m
             behind it and 0.088 m up, so braking harder than 9.81 x 0.029
             / 0.088 = 3.2 m/s^2 would lift the caster and tip the robot
             onto its nose. A full brake, the torque plus the damping below,
             is 2.0 m/s^2 at 0.7 m/s and 3.0 m/s^2 at the top speed.
             Viscous loss of the drive 0.0004 N m s/rad (an estimate): the
             top speed against it is 0.025 x 0.033 / 0.0004 = 2.1 m/s.
             Reflected rotor inertia 1e-5 kg m^2 (an estimate). -->
        <joint type="hinge" axis="0 1 0" damping="0.0004" armature="1e-5"
          actuatorfrcrange="-0.025 0.025"/>
        <!-- Tyre: 0.033 m radius, 0.018 m wide, 0.0285 kg. It touches the
             floor through the ellipsoid of class "tread" (see
             models/robot.xml for why); this cylinder carries the mass and
             the look and does not collide. -->
        <geom type="cylinder" size="0.033 0.009" euler="1.5707963 0 0" mass="0.02849894"
          contype="0" conaffinity="0" group="2" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="tread">
        <!-- The tyre's contact: one point under the axle, friction 1.
             Massless: the cylinder above has the inertia. -->
        <geom type="ellipsoid" size="0.033 0.009 0.033" mass="0"
          friction="1 0.005 0.0001" group="3" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="caster">
        <!-- Ball caster: 0.006 m radius, 0.005 kg, frictionless (condim 1)
             and winning the contact parameters against the floor
             (priority 1). -->
        <geom type="sphere" size="0.006" mass="0.005" condim="1" priority="1"
          rgba="0.7 0.7 0.7 1"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="burger" pos="0 0 0.033" childclass="burger">
      <freejoint name="root"/>
      <!-- Body: the URDF's collision box, 0.140 x 0.140 x 0.143 m, from
           0.0085 m to 0.1515 m above the floor, 0.032 m behind the axle;
           0.8257 kg (plates, battery, boards, the two motors). -->
      <geom name="chassis" type="box" size="0.07 0.07 0.0715" pos="-0.032 0 0.047"
        mass="0.82573504" rgba="0.25 0.25 0.25 1"/>
      <!-- LDS laser scanner: 0.055 m radius, 0.0315 m tall, from 0.160 m
           to 0.191 m above the floor; 0.114 kg. -->
      <geom name="scanner" type="cylinder" size="0.055 0.01575" pos="-0.017 0 0.1425" mass="0.114"
        rgba="0.15 0.15 0.15 1"/>
      <!-- Ball caster 0.081 m behind the axle, touching the floor. -->
      <geom name="caster" class="caster" pos="-0.081 0 -0.027"/>
      <!-- Heading marker on the scanner. -->
      <geom name="nose" class="visual" type="box" size="0.03 0.006 0.001" pos="0.008 0 0.159"
        rgba="0.1 0.8 0.3 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- Wheels 0.08 m either side of the centre: track 0.16 m. -->
      <body name="left_wheel" pos="0 0.08 0">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_tyre" class="wheel"/>
        <geom name="left_tread" class="tread"/>
      </body>
      <body name="right_wheel" pos="0 -0.08 0">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_tyre" class="wheel"/>
        <geom name="right_tread" class="tread"/>
      </body>
    </body>
  </worldbody>

  <!-- ovruf/robot.py drops these and adds its own, with the same names; they
       are here so that the file also runs on its own. -->
  <actuator>
    <motor name="left" joint="left_wheel" ctrlrange="-0.025 0.025"/>
    <motor name="right" joint="right_wheel" ctrlrange="-0.025 0.025"/>
  </actuator>
</mujoco>
