<!-- Pick the block and place it in an open bin (inside 10 x 10 cm, walls 5 cm high) whose
     body is moved on every reset. -->
<mujoco model="lgr2_bin">
  <include file="fetch_frame_scene.xml"/>
  <include file="block.xml"/>
  <worldbody>
    <body name="bin" pos="1.30 0.95 0.40">
      <geom name="bin_floor" type="box" pos="0 0 0.0025" size="0.055 0.055 0.0025" rgba="0.15 0.35 0.75 1"/>
      <geom name="bin_wall_xp" type="box" pos="0.0525 0 0.025" size="0.0025 0.055 0.025" rgba="0.15 0.35 0.75 1"/>
      <geom name="bin_wall_xn" type="box" pos="-0.0525 0 0.025" size="0.0025 0.055 0.025" rgba="0.15 0.35 0.75 1"/>
      <geom name="bin_wall_yp" type="box" pos="0 0.0525 0.025" size="0.05 0.0025 0.025" rgba="0.15 0.35 0.75 1"/>
      <geom name="bin_wall_yn" type="box" pos="0 -0.0525 0.025" size="0.05 0.0025 0.025" rgba="0.15 0.35 0.75 1"/>
    </body>
    <site name="goal" pos="1.30 0.95 0.425" size="0.02" rgba="0.1 0.8 0.2 0.5"/>
  </worldbody>
</mujoco>
