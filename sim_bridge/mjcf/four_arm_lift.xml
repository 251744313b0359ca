<!-- four-arm-lift (thesis §8.4.1): "an extension of the dual-arm-lift environment and uses two additional
     robot arms to lift the pot"; "the pot weight is increased to keep the coordination requirement".
     Four Pandas at 90° intervals around the table (mount_0..mount_3, prefixes arm_0/..arm_3/), a pot with
     a handle on each wall. Same geometry as dual_arm_lift.xml: base 0.62 m from the pot's centre, grip
     points 0.12 m from it, 0.08 m up. -->
<mujoco model="four_arm_lift">
  <include file="lift_common.xml"/>
  <worldbody>
    <geom name="pedestal_0" type="cylinder" size="0.09 0.375" pos="-0.62 0 -0.375" class="static"/>
    <geom name="pedestal_1" type="cylinder" size="0.09 0.375" pos="0.62 0 -0.375" class="static"/>
    <geom name="pedestal_2" type="cylinder" size="0.09 0.375" pos="0 -0.62 -0.375" class="static"/>
    <geom name="pedestal_3" type="cylinder" size="0.09 0.375" pos="0 0.62 -0.375" class="static"/>
    <frame name="mount_0" pos="-0.62 0 0"/>
    <frame name="mount_1" pos="0.62 0 0" quat="0 0 0 1"/>
    <frame name="mount_2" pos="0 -0.62 0" quat="0.70710678 0 0 0.70710678"/>
    <frame name="mount_3" pos="0 0.62 0" quat="0.70710678 0 0 -0.70710678"/>

    <!-- Mass 4 kg (the thesis gives no value): 1 kg per arm, twice the dual-arm pot's share (0.5 kg),
         and more than one Panda's rated 3 kg payload. -->
    <body name="pot" pos="0 0 0">
      <freejoint name="pot_joint"/>
      <inertial pos="0 0 0.04" mass="4.0" diaginertia="0.0120 0.0120 0.0171"/>
      <geom name="pot_base" class="pot" size="0.08 0.08 0.005" pos="0 0 0.005" contype="1" conaffinity="1"/>
      <geom name="pot_wall_px" class="pot" size="0.005 0.08 0.05" pos="0.075 0 0.05"/>
      <geom name="pot_wall_nx" class="pot" size="0.005 0.08 0.05" pos="-0.075 0 0.05"/>
      <geom name="pot_wall_py" class="pot" size="0.07 0.005 0.05" pos="0 0.075 0.05"/>
      <geom name="pot_wall_ny" class="pot" size="0.07 0.005 0.05" pos="0 -0.075 0.05"/>
      <geom name="handle_0" class="pot" size="0.03 0.05 0.008" pos="-0.11 0 0.08" rgba=".2 .2 .2 1"/>
      <geom name="handle_1" class="pot" size="0.03 0.05 0.008" pos="0.11 0 0.08" rgba=".2 .2 .2 1"/>
      <geom name="handle_2" class="pot" size="0.05 0.03 0.008" pos="0 -0.11 0.08" rgba=".2 .2 .2 1"/>
      <geom name="handle_3" class="pot" size="0.05 0.03 0.008" pos="0 0.11 0.08" rgba=".2 .2 .2 1"/>
      <site name="grip_0" pos="-0.12 0 0.08" size="0.006" rgba="1 .8 0 1"/>
      <site name="grip_1" pos="0.12 0 0.08" size="0.006" rgba="1 .8 0 1"/>
      <site name="grip_2" pos="0 -0.12 0.08" size="0.006" rgba="1 .8 0 1"/>
      <site name="grip_3" pos="0 0.12 0.08" size="0.006" rgba="1 .8 0 1"/>
    </body>
  </worldbody>
  <equality>
    <connect name="weld_0" body1="pot" body2="arm_0/panda_hand_tcp" anchor="-0.12 0 0.08"/>
    <connect name="weld_1" body1="pot" body2="arm_1/panda_hand_tcp" anchor="0.12 0 0.08"/>
    <connect name="weld_2" body1="pot" body2="arm_2/panda_hand_tcp" anchor="0 -0.12 0.08"/>
    <connect name="weld_3" body1="pot" body2="arm_3/panda_hand_tcp" anchor="0 0.12 0.08"/>
  </equality>
  <contact>
    <exclude body1="pot" body2="arm_0/panda_hand"/>
    <exclude body1="pot" body2="arm_1/panda_hand"/>
    <exclude body1="pot" body2="arm_2/panda_hand"/>
    <exclude body1="pot" body2="arm_3/panda_hand"/>
  </contact>
</mujoco>
