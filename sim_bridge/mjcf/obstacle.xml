<!-- Obstacle-avoidance reaching (thesis chapter 7): the TCP reaches a goal
     while avoiding cuboid, sphere and cylinder obstacles, each kind with its
     own texture. There are 3 slots; each slot holds one body per kind, and
     simulation.py moves the sampled kind of each used slot into place (type,
     pose, size and colour re-sampled on every reset) and parks the others
     under the floor, out of sight and out of reach. Obstacles are static
     (mocap) bodies that collide with the arm. Textures are grey so that the
     sampled material colour tints them. -->
<mujoco model="obstacle">
  <include file="common.xml"/>
  <asset>
    <texture name="obstacle_cuboid" type="cube" builtin="checker" rgb1="1 1 1" rgb2=".35 .35 .35" width="64" height="64"/>
    <texture name="obstacle_sphere" type="2d" builtin="gradient" rgb1="1 1 1" rgb2=".3 .3 .3" width="64" height="64"/>
    <texture name="obstacle_cylinder" type="2d" builtin="flat" rgb1="1 1 1" mark="random" random="0.2" markrgb=".2 .2 .2" width="64" height="64"/>
    <material name="obstacle0_cuboid" texture="obstacle_cuboid"/>
    <material name="obstacle0_sphere" texture="obstacle_sphere" texrepeat="2 2"/>
    <material name="obstacle0_cylinder" texture="obstacle_cylinder" texrepeat="3 3"/>
    <material name="obstacle1_cuboid" texture="obstacle_cuboid"/>
    <material name="obstacle1_sphere" texture="obstacle_sphere" texrepeat="2 2"/>
    <material name="obstacle1_cylinder" texture="obstacle_cylinder" texrepeat="3 3"/>
    <material name="obstacle2_cuboid" texture="obstacle_cuboid"/>
    <material name="obstacle2_sphere" texture="obstacle_sphere" texrepeat="2 2"/>
    <material name="obstacle2_cylinder" texture="obstacle_cylinder" texrepeat="3 3"/>
  </asset>
  <default>
    <default class="obstacle">
      <geom contype="1" conaffinity="1" friction="0.5 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
    <!-- Static RGB camera in front of the robot, closer than the reach/push camera:
         the obstacles (3-6 cm) must cover enough of a 128x128 image for the beta-VAE
         to encode them (from the reach/push camera, 1.6 m away, they took 5-8 pixels and
         the trained VAE reconstructed the arm only). Looks back along (-0.7, 0, -0.15)
         at the workspace in front of the robot; x axis along world +y. -->
    <camera name="scene" pos="1.1 0.0 0.5" xyaxes="0 1 0 -0.15 0 0.7" fovy="50"/>
    <!-- Visual only: no collision. Red, as in the thesis' figures. -->
    <site name="goal" pos="0.5 0 0.3" size="0.02" type="sphere" rgba="0.9 0.1 0.1 0.8"/>
    <body name="obstacle0_cuboid" mocap="true" pos="0 0 -5"><geom name="obstacle0_cuboid" class="obstacle" type="box" size="0.04 0.04 0.04" material="obstacle0_cuboid"/></body>
    <body name="obstacle0_sphere" mocap="true" pos="0 0 -5"><geom name="obstacle0_sphere" class="obstacle" type="sphere" size="0.04" material="obstacle0_sphere"/></body>
    <body name="obstacle0_cylinder" mocap="true" pos="0 0 -5"><geom name="obstacle0_cylinder" class="obstacle" type="cylinder" size="0.04 0.06" material="obstacle0_cylinder"/></body>
    <body name="obstacle1_cuboid" mocap="true" pos="0 0 -5"><geom name="obstacle1_cuboid" class="obstacle" type="box" size="0.04 0.04 0.04" material="obstacle1_cuboid"/></body>
    <body name="obstacle1_sphere" mocap="true" pos="0 0 -5"><geom name="obstacle1_sphere" class="obstacle" type="sphere" size="0.04" material="obstacle1_sphere"/></body>
    <body name="obstacle1_cylinder" mocap="true" pos="0 0 -5"><geom name="obstacle1_cylinder" class="obstacle" type="cylinder" size="0.04 0.06" material="obstacle1_cylinder"/></body>
    <body name="obstacle2_cuboid" mocap="true" pos="0 0 -5"><geom name="obstacle2_cuboid" class="obstacle" type="box" size="0.04 0.04 0.04" material="obstacle2_cuboid"/></body>
    <body name="obstacle2_sphere" mocap="true" pos="0 0 -5"><geom name="obstacle2_sphere" class="obstacle" type="sphere" size="0.04" material="obstacle2_sphere"/></body>
    <body name="obstacle2_cylinder" mocap="true" pos="0 0 -5"><geom name="obstacle2_cylinder" class="obstacle" type="cylinder" size="0.04 0.06" material="obstacle2_cylinder"/></body>
  </worldbody>
</mujoco>
