<!-- Goal reaching: the TCP goes to a goal sampled in the workspace. -->
<mujoco model="reach">
  <include file="common.xml"/>
  <worldbody>
    <!-- Visual only: no collision. -->
    <site name="goal" pos="0.5 0 0.3" size="0.02" type="sphere" rgba="0.1 0.9 0.2 0.7"/>
  </worldbody>
</mujoco>
