<!-- Goal reaching: the TCP goes to a goal sampled in the workspace. -->
<mujoco model="reach">
  <include file="common.xml"/>
  <worldbody>
    <!-- Static RGB camera in front of the robot, looking back at the workspace
         centre (0.4, 0, 0.2): x axis along world +y, optical axis along
         (-1.1, 0, -0.7). -->
    <camera name="scene" pos="1.5 0.0 0.9" xyaxes="0 1 0 -0.7 0 1.1" fovy="55"/>
    <!-- Visual only: no collision. -->
    <site name="goal" pos="0.5 0 0.3" size="0.02" type="sphere" rgba="0.1 0.9 0.2 0.7"/>
  </worldbody>
</mujoco>
