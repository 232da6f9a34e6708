<!--
  Single-cylinder test bench of the paper's single-cylinder cases: a horizontal cylinder moving a
  lumped piston + load mass M = 250 kg against viscous damping By = 1000 N s/m (paper Table 3) and
  an external force FL on the rod. The slide joint "rod" is the rod position y, 0 = fully retracted.
  Its range is the end stop; rnmujoco.model.load_bench sets it to the AC or DE stroke (read from
  roughneck.xml), and sets mass and damping from the parameters file.
-->
<mujoco model="cylinder_bench">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" gravity="0 0 -9.81" integrator="Euler"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <material name="barrel" rgba="0.15 0.35 0.75 1" specular="0.5"/>
    <material name="chrome" rgba="0.85 0.87 0.9 1" specular="1"/>
    <material name="mass" rgba="0.6 0.6 0.62 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1"/>
    <camera name="side" pos="0.4 -2.2 0.3" xyaxes="1 0 0 0 0 1"/>
    <body name="frame">
      <geom name="barrel_tube" type="cylinder" size="0.095 0.25" pos="-0.25 0 0"
            zaxis="1 0 0" material="barrel"/>
    </body>
    <!-- Lumped piston + rod + load: M and By; end stops = joint range (stiff limit). -->
    <body name="piston" pos="0 0 0">
      <!-- frictionloss (seal friction) is set by the code when friction is on; stiff like the
           stop so that it sticks instead of creeping -->
      <joint name="rod" type="slide" axis="1 0 0" range="0 0.3" damping="1000"
             solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"
             solreffriction="0.001 1" solimpfriction="0.9999 0.9999 0.001"/>
      <inertial pos="0 0 0" mass="250" diaginertia="1 1 1"/>
      <geom name="rod_shaft" type="cylinder" size="0.0375 0.25" pos="0.05 0 0" zaxis="1 0 0"
            material="chrome"/>
      <geom name="load_block" type="box" size="0.12 0.15 0.15" pos="0.42 0 0" material="mass"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Hydraulic rod force P1*A1 - P2*A2 [N], positive = extension. -->
    <motor name="cylinder" joint="rod" gear="1"/>
    <!-- External load FL [N] as in paper eq 15 (positive FL opposes extension): ctrl = -FL. -->
    <motor name="load" joint="rod" gear="1"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0"/>
  </keyframe>
</mujoco>
