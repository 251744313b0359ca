<!-- Shared parts of the CLAS lifting scenes (thesis §8.4.1): physics options, lights, floor and table.
     World frame: z up, the table top at z = 0, the pot's rest position at the origin.
     Collision classes (contype / conaffinity bits; two geoms touch when one's contype shares a bit
     with the other's conaffinity):
       table and pot base ... 1 / 1   (pot on the table; arms on both)
       pot walls, handles ... 0 / 2   (arms only: the walls stay out of the table contact)
       arm capsules ......... 2 / 1   (added by sim_bridge/lift_scene.py; arms touch table, pot, not each other)
     The robots' mesh geoms are visual only. -->
<mujoco model="clas_lift_common">
  <!-- 2 ms physics step (robosuite's default, on which the thesis's environments were built). -->
  <option timestep="0.002" integrator="implicitfast" cone="pyramidal"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
  </visual>
  <default>
    <!-- The welds: as stiff as the 2 ms step allows (time constant 2 dt, impedance up to 0.999). With
         MuJoCo's default (0.02 s, 0.9-0.95) arms driven at full speed into the table stretched a weld by
         5 cm; with these it stays under 0.3 mm (test/test_clas_envs.py). -->
    <equality solref="0.004 1" solimp="0.99 0.999 0.001"/>
    <default class="static">
      <geom contype="0" conaffinity="0" rgba=".4 .4 .42 1"/>
    </default>
    <default class="pot">
      <geom type="box" contype="0" conaffinity="2" rgba=".55 .25 .2 1" friction="0.8 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0 -1 2" dir="0 0.4 -1" directional="true" castshadow="false" diffuse=".6 .6 .6"/>
    <geom name="floor" type="plane" size="3 3 0.05" pos="0 0 -0.75" class="static" rgba=".25 .28 .3 1"/>
    <!-- Table top at z = 0: 0.8 m x 0.8 m, 4 cm thick. -->
    <geom name="table" type="box" size="0.4 0.4 0.02" pos="0 0 -0.02" contype="1" conaffinity="1"
          friction="0.8 0.005 0.0001" rgba=".78 .78 .76 1"/>
  </worldbody>
</mujoco>
