<!-- dual-arm-lift (thesis §8.4.1): two Pandas on mounts at either side of the table lift a pot by its two
     handles. The arms are attached by sim_bridge/lift_scene.py at mount_0 and mount_1 with the prefixes arm_0/ and
     arm_1/; each handle is held by a connect constraint to its arm's TCP ("a distance constraint ...
     because it constrains the position but leaves rotational coordinates free").
     Geometry: in the home posture (sim_bridge.lift_scene.Q_HOME) the TCP is 0.50 m in front of the base, 0.08 m
     above the base's plane; a base 0.62 m from the pot's centre puts the TCP on the handle's grip point
     (0.12 m from the centre, 0.08 m up). -->
<mujoco model="dual_arm_lift">
  <include file="lift_common.xml"/>
  <worldbody>
    <!-- Mounts: pedestals whose tops are level with the table top; each base faces the pot. -->
    <geom name="pedestal_0" type="cylinder" size="0.09 0.375" pos="-0.62 0 -0.375" class="static"/>
    <geom name="pedestal_1" type="cylinder" size="0.09 0.375" pos="0.62 0 -0.375" class="static"/>
    <frame name="mount_0" pos="-0.62 0 0"/>
    <frame name="mount_1" pos="0.62 0 0" quat="0 0 0 1"/>

    <!-- The pot: an open box 0.16 m square and 0.10 m high with a handle on the -x and +x walls;
         its frame is the centre of its bottom face, so the height of that frame above the table top is
         the d of reward B.1. Mass: 1 kg (the thesis gives none; about robosuite's pot). -->
    <body name="pot" pos="0 0 0">
      <freejoint name="pot_joint"/>
      <inertial pos="0 0 0.04" mass="1.0" diaginertia="0.0030 0.0030 0.0043"/>
      <geom name="pot_base" class="pot" size="0.08 0.08 0.005" pos="0 0 0.005" contype="1" conaffinity="1"/>
      <geom name="pot_wall_px" class="pot" size="0.005 0.08 0.05" pos="0.075 0 0.05"/>
      <geom name="pot_wall_nx" class="pot" size="0.005 0.08 0.05" pos="-0.075 0 0.05"/>
      <geom name="pot_wall_py" class="pot" size="0.07 0.005 0.05" pos="0 0.075 0.05"/>
      <geom name="pot_wall_ny" class="pot" size="0.07 0.005 0.05" pos="0 -0.075 0.05"/>
      <geom name="handle_0" class="pot" size="0.03 0.05 0.008" pos="-0.11 0 0.08" rgba=".2 .2 .2 1"/>
      <geom name="handle_1" class="pot" size="0.03 0.05 0.008" pos="0.11 0 0.08" rgba=".2 .2 .2 1"/>
      <site name="grip_0" pos="-0.12 0 0.08" size="0.006" rgba="1 .8 0 1"/>
      <site name="grip_1" pos="0.12 0 0.08" size="0.006" rgba="1 .8 0 1"/>
    </body>
  </worldbody>
  <equality>
    <!-- anchor: the grip point in the pot's frame; the TCP-side anchor is set at every reset
         (sim_bridge.lift_scene.reset_lift) so that the constraint holds exactly where the episode starts. -->
    <connect name="weld_0" body1="pot" body2="arm_0/panda_hand_tcp" anchor="-0.12 0 0.08"/>
    <connect name="weld_1" body1="pot" body2="arm_1/panda_hand_tcp" anchor="0.12 0 0.08"/>
  </equality>
  <contact>
    <!-- The hand holding a handle would otherwise press into it. -->
    <exclude body1="pot" body2="arm_0/panda_hand"/>
    <exclude body1="pot" body2="arm_1/panda_hand"/>
  </contact>
</mujoco>
