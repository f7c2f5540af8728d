<!-- A 4 cm cube on a free joint; gripped by friction between the fingers. -->
<mujoco model="block">
  <worldbody>
    <body name="block" pos="1.30 0.75 0.42">
      <freejoint name="block"/>
      <geom name="block" type="box" size="0.02 0.02 0.02" mass="0.1" friction="1.5 0.01 0.0001" condim="4"
            rgba="0.85 0.15 0.12 1"/>
    </body>
  </worldbody>
</mujoco>
