<mujoco model="lgr2_pick_place">
  <include file="fetch_frame_scene.xml"/>
  <include file="block.xml"/>
  <worldbody>
    <site name="goal" pos="1.30 0.75 0.55" size="0.02" rgba="0.1 0.8 0.2 0.5"/>
  </worldbody>
</mujoco>
