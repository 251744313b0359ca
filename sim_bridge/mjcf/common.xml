<!-- Shared parts of every scene: physics options, lights, table, floor (each scene
     places its own camera, named "scene").
     World frame (REP-103): x forward from the robot base, z up; the Panda's
     base (panda_link0) stands at the origin on the table top (z = 0). -->
<mujoco model="panda_scene">
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1=".25 .28 .3" rgb2=".2 .22 .25" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <texture name="table" type="2d" builtin="flat" rgb1=".78 .78 .76" width="64" height="64"/>
    <material name="table" texture="table" specular="0.1"/>
    <texture name="wood" type="2d" builtin="flat" rgb1=".62 .42 .22" mark="random" random="0.25" markrgb=".45 .29 .13" width="64" height="64"/>
    <material name="wood" texture="wood" specular="0.05"/>
  </asset>
  <worldbody>
    <!-- The Panda (panda_link0) is attached here by scenes.py. -->
    <frame name="robot_mount" pos="0 0 0"/>
    <!-- No shadows: software rendering of shadow maps costs 15x the frame. -->
    <light name="key" pos="0.8 -0.6 1.6" dir="-0.3 0.4 -1" directional="true" castshadow="false" diffuse="0.5 0.5 0.5"/>
    <light name="fill" pos="0.8 0.8 1.4" dir="-0.2 -0.5 -1" directional="true" castshadow="false" diffuse="0.25 0.25 0.25"/>
    <geom name="floor" type="plane" size="3 3 0.05" pos="0 0 -0.75" material="floor" contype="0" conaffinity="0"/>
    <!-- Table top at z = 0; 1.2 m deep, 1.5 m wide, 2 cm thick. -->
    <geom name="table" type="box" size="0.6 0.75 0.02" pos="0.4 0 -0.02" material="table" friction="0.5 0.005 0.0001"/>
  </worldbody>
</mujoco>
