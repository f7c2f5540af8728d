<!-- Maze navigation: the closed gripper slides at table height; the wall blocks of the
     grid are added as collision boxes by lgr2_ros.envs.maze and switched on per layout. -->
<mujoco model="lgr2_maze">
  <include file="fetch_frame_scene.xml"/>
  <asset>
    <material name="wall" rgba="0.30 0.45 0.65 1"/>
  </asset>
  <worldbody>
    <site name="goal" pos="1.30 0.75 0.42" size="0.02" rgba="0.1 0.8 0.2 0.5"/>
  </worldbody>
</mujoco>
