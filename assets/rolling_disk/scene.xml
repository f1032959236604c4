<mujoco model="rolling_disk scene">
  <include file="rolling_disk.xml"/>
  <include file="../common/floor.xml"/>

  <statistic center="0 0 0.1" extent="1.5"/>

  <!-- The tyre-floor contact as an explicit pair: it alone can give the friction dimensions
    their own reference (solreffriction) apart from the normal one.  Its values are the "ideal"
    preset's (the wheel_contact geom's); mjosc/physics/robots/disk.py edits them per preset. -->
  <contact>
    <pair name="tyre_floor" geom1="wheel_contact" geom2="floor" condim="3"
      friction="100 100 0.005 0.0001 0.0001" solref="-1e6 -3000" solimp="0.9 0.95 0.001 0.5 2"/>
  </contact>

  <worldbody>
    <camera name="overview" pos="0.6 -3.2 3.0" xyaxes="1 0 0 0 0.68 0.73"/>
  </worldbody>
</mujoco>
