<!-- A vertical disk rolling on a plane: the "ideal unicycle" robot of mjosc.

  Kinematic chain: carriage (slide x, slide y, slide z, steer about the vertical)
  -> wheel (spin about the axle).  The carriage has no roll or pitch joint, so the
  disk is kept upright; it is steered about the vertical axis and driven about its
  axle by velocity actuators.  Rolling without slipping is not imposed: it comes
  from the friction contact between the wheel and the floor.

  The contact geom is a sphere of the wheel's radius: a cylinder touches the
  plane at two points, whose friction resists steering.  The values below are
  the "ideal" preset (stiff, high-friction contact); mjosc/physics/robots/disk.py documents
  both presets and applies the "realistic" one on the compiled model.
-->
<mujoco model="rolling_disk">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.0005" integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="rolling_disk">
      <joint damping="0" armature="0" limited="false"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
        <default class="tyre">
          <geom type="cylinder" size="0.1 0.01" zaxis="0 1 0" rgba="0.15 0.15 0.15 1"/>
        </default>
        <default class="hub_mark">
          <geom type="box" size="0.085 0.0105 0.008" rgba="0.95 0.55 0.1 1"/>
        </default>
        <default class="heading_mark">
          <geom type="box" size="0.02 0.004 0.004" rgba="0.2 0.6 0.95 1"/>
        </default>
      </default>
      <default class="collision">
        <!-- priority: the wheel's contact parameters win over the floor's. -->
        <geom type="sphere" size="0.1" group="3" density="0" condim="3" priority="1"
          friction="100 0.005 0.0001" solref="-1e6 -3000" solimp="0.9 0.95 0.001"/>
      </default>
      <default class="drive">
        <velocity kv="20"/>
      </default>
      <default class="steering">
        <velocity kv="150"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="carriage" pos="0 0 0.1" childclass="rolling_disk">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0"/>
      <joint name="slide_z" type="slide" axis="0 0 1"/>
      <joint name="steer" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
      <!-- Sensing point: the axle midpoint, x forward, y along the axle. -->
      <site name="axle_mid" pos="0 0 0" size="0.005" group="4"/>
      <geom name="heading_mark" class="heading_mark" pos="0.12 0 0"/>
      <camera name="track" mode="trackcom" pos="-1 -1.6 1" xyaxes="0.848 -0.53 0 0.248 0.397 0.884"/>
      <body name="wheel">
        <joint name="axle" type="hinge" axis="0 1 0"/>
        <!-- A uniform disk of 1 kg, radius 0.1 m. -->
        <inertial pos="0 0 0" mass="1" diaginertia="0.0025 0.005 0.0025"/>
        <geom name="tyre" class="tyre"/>
        <geom name="hub_mark" class="hub_mark"/>
        <geom name="wheel_contact" class="collision"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- ctrl: axle rate in rad/s (forward speed v = radius * rate). -->
    <velocity name="drive" class="drive" joint="axle"/>
    <!-- ctrl: steering rate w in rad/s. -->
    <velocity name="steer" class="steering" joint="steer"/>
  </actuator>

  <sensor>
    <framepos name="axle_pos" objtype="site" objname="axle_mid"/>
    <framequat name="axle_quat" objtype="site" objname="axle_mid"/>
    <velocimeter name="axle_vel" site="axle_mid"/>
    <gyro name="axle_gyro" site="axle_mid"/>
    <jointvel name="axle_rate" joint="axle"/>
    <jointpos name="axle_angle" joint="axle"/>
  </sensor>
</mujoco>
