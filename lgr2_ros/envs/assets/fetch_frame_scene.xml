<!-- Shared scene of the Fetch-frame tasks: the table (top at z = 0.40), a Cartesian
     parallel-jaw gripper on slide joints driven by force-limited position servos (so walls
     and objects push back), and a RealSense D435 stand-in camera. The gripper body origin
     is the grip point between the fingertips, so its joint positions are its world xyz. -->
<mujoco model="fetch_frame_scene">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <default>
    <geom solref="0.01 1" solimp="0.95 0.99 0.001"/>
    <default class="finger">
      <geom type="box" size="0.010 0.006 0.020" mass="0.03" friction="1.5 0.01 0.0001" condim="4"
            rgba="0.25 0.25 0.28 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.20 0.22 0.25" rgb2="0.28 0.30 0.33"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="table" rgba="0.55 0.47 0.38 1"/>
    <material name="gripper" rgba="0.35 0.35 0.40 1"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="1.3 0.75 2.5" dir="0 0 -1" castshadow="false"
           diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor"/>
    <geom name="table" type="box" pos="1.30 0.75 0.20" size="0.25 0.35 0.20" material="table"
          friction="1 0.005 0.0001"/>
    <!-- Facing the robot over the table, optical axis through the table centre. -->
    <camera name="realsense" pos="1.95 0.75 1.05" xyaxes="0 1 0 -0.7071 0 0.7071" fovy="42.6"/>

    <body name="gripper" gravcomp="1">
      <joint name="grip_x" type="slide" axis="1 0 0"/>
      <joint name="grip_y" type="slide" axis="0 1 0"/>
      <joint name="grip_z" type="slide" axis="0 0 1"/>
      <site name="grip" size="0.006" rgba="1 0.2 0.2 0.6" group="3"/>
      <geom name="palm" type="box" pos="0 0 0.034" size="0.012 0.055 0.012" mass="0.2" material="gripper"/>
      <body name="finger_l" gravcomp="1">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.045" damping="0.5"/>
        <geom name="finger_l" class="finger" pos="0 0.006 0.002"/>
      </body>
      <body name="finger_r" gravcomp="1">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.045" damping="0.5"/>
        <geom name="finger_r" class="finger" pos="0 -0.006 0.002"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="finger_l" body2="finger_r"/>
  </contact>

  <!-- A parallel-jaw hand: the right finger mirrors the left one, one actuator drives both. -->
  <equality>
    <joint joint1="finger_r" joint2="finger_l" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <position name="grip_x" joint="grip_x" kp="4000" kv="65" forcerange="-50 50"/>
    <position name="grip_y" joint="grip_y" kp="4000" kv="65" forcerange="-50 50"/>
    <position name="grip_z" joint="grip_z" kp="4000" kv="65" forcerange="-50 50"/>
    <position name="fingers" joint="finger_l" kp="2000" kv="10" ctrlrange="0 0.045" forcerange="-40 40"/>
  </actuator>
</mujoco>
