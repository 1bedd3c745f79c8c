<!-- The hopper dog of Marks et al. (1997) §4.2: a body with a head on a 1-DOF neck, two ears
     with 2 actuated DOF each (plus a passive floppy tip), a tail with 2 actuated DOF (plus two
     passive springy segments), and one springy telescopic leg on a 2-DOF hip.
     DOF: free body 6 + neck 1 + ears 2x(2+1) + tail 2+2+2 + hip 2 + leg 1 + ankle 2 = 24.
     Units: metres, kilograms, seconds.
     Step: 4 ms with the implicit-in-velocity integrator. Measured on 12 inputs of the default
     neighbourhood, the output vectors at 4 ms differ from those at 2 ms by 0.03-0.13 in the
     scaled output space, against a median distance of 2.2 between entries: half the cost for
     a difference no gallery shows. -->
<mujoco model="hopper_dog">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.004" integrator="implicitfast"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="1024" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
  </visual>
  <default>
    <joint damping="0.02" armature="0.002"/>
    <geom contype="0" conaffinity="0" friction="1.2 0.02 0.002" rgba="0.82 0.62 0.38 1"/>
    <default class="passive">
      <joint stiffness="1.5" damping="0.02"/>
    </default>
  </default>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.72 0.78 0.84" rgb2="0.32 0.35 0.40" width="64" height="64"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.42 0.44 0.46" rgb2="0.50 0.52 0.54" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 -2 5" dir="0 0.3 -1" directional="true" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="400 10 0.1" material="grid" rgba="0.5 0.5 0.5 1" contype="1" conaffinity="1"/>
    <body name="torso" pos="0 0 0.75">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0 -2.3 0.35" xyaxes="1 0 0 0 0.12 1"/>
      <geom name="torso" type="capsule" fromto="-0.2 0 0 0.2 0 0" size="0.1" mass="6"/>
      <body name="head" pos="0.26 0 0.12">
        <joint name="neck" axis="0 1 0" range="-70 70"/>
        <geom name="skull" type="sphere" size="0.085" mass="0.6"/>
        <geom name="snout" type="capsule" fromto="0.04 0 -0.02 0.16 0 -0.04" size="0.04" mass="0.2"/>
        <geom name="nose" type="sphere" pos="0.17 0 -0.04" size="0.02" rgba="0.1 0.1 0.1 1" mass="0.01"/>
        <body name="ear_l" pos="-0.01 0.055 0.06">
          <joint name="ear_l_pitch" axis="0 1 0" range="-90 90"/>
          <joint name="ear_l_roll" axis="1 0 0" range="-90 90"/>
          <geom name="ear_l" type="capsule" fromto="0 0 0 0 0.015 0.09" size="0.018" mass="0.03" rgba="0.55 0.38 0.22 1"/>
          <body name="ear_l_tip" pos="0 0.015 0.09">
            <joint name="ear_l_flop" class="passive" axis="1 0 0" range="-80 80"/>
            <geom type="capsule" fromto="0 0 0 0 0.01 0.06" size="0.014" mass="0.01" rgba="0.55 0.38 0.22 1"/>
          </body>
        </body>
        <body name="ear_r" pos="-0.01 -0.055 0.06">
          <joint name="ear_r_pitch" axis="0 1 0" range="-90 90"/>
          <joint name="ear_r_roll" axis="-1 0 0" range="-90 90"/>
          <geom name="ear_r" type="capsule" fromto="0 0 0 0 -0.015 0.09" size="0.018" mass="0.03" rgba="0.55 0.38 0.22 1"/>
          <body name="ear_r_tip" pos="0 -0.015 0.09">
            <joint name="ear_r_flop" class="passive" axis="-1 0 0" range="-80 80"/>
            <geom type="capsule" fromto="0 0 0 0 -0.01 0.06" size="0.014" mass="0.01" rgba="0.55 0.38 0.22 1"/>
          </body>
        </body>
      </body>
      <body name="tail" pos="-0.27 0 0.04">
        <joint name="tail_pitch" axis="0 1 0" range="-80 80"/>
        <joint name="tail_yaw" axis="0 0 1" range="-80 80"/>
        <geom type="capsule" fromto="0 0 0 -0.1 0 0.04" size="0.022" mass="0.08"/>
        <body name="tail2" pos="-0.1 0 0.04">
          <joint name="tail2_pitch" class="passive" axis="0 1 0" range="-60 60"/>
          <joint name="tail2_yaw" class="passive" axis="0 0 1" range="-60 60"/>
          <geom type="capsule" fromto="0 0 0 -0.09 0 0.03" size="0.018" mass="0.04"/>
          <body name="tail3" pos="-0.09 0 0.03">
            <joint name="tail3_pitch" class="passive" axis="0 1 0" range="-60 60"/>
            <joint name="tail3_yaw" class="passive" axis="0 0 1" range="-60 60"/>
            <geom type="capsule" fromto="0 0 0 -0.08 0 0.02" size="0.014" mass="0.02" rgba="0.95 0.92 0.85 1"/>
          </body>
        </body>
      </body>
      <body name="thigh" pos="0.0255 0 -0.06">
        <joint name="hip_pitch" axis="0 1 0" range="-50 50" damping="0.1"/>
        <joint name="hip_roll" axis="1 0 0" range="-50 50" damping="0.1"/>
        <geom name="thigh" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.04" mass="0.6"/>
        <body name="shin" pos="0 0 -0.25">
          <joint name="leg" type="slide" axis="0 0 -1" range="-0.12 0.1" stiffness="0" damping="2"/>
          <geom name="shin" type="capsule" fromto="0 0 0.08 0 0 -0.18" size="0.022" mass="0.15" rgba="0.3 0.3 0.32 1"/>
          <body name="foot" pos="0 0 -0.2">
            <joint name="ankle_pitch" class="passive" axis="0 1 0" range="-20 20" stiffness="3"/>
            <joint name="ankle_roll" class="passive" axis="1 0 0" range="-20 20" stiffness="3"/>
            <geom name="foot" type="sphere" size="0.03" mass="0.05" contype="1" conaffinity="1" rgba="0.15 0.15 0.15 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_pitch" joint="hip_pitch" ctrlrange="-80 80"/>
    <motor name="hip_roll" joint="hip_roll" ctrlrange="-80 80"/>
    <motor name="leg" joint="leg" ctrlrange="-2000 2000"/>
    <motor name="neck" joint="neck" ctrlrange="-8 8"/>
    <motor name="ear_l_pitch" joint="ear_l_pitch" ctrlrange="-1 1"/>
    <motor name="ear_l_roll" joint="ear_l_roll" ctrlrange="-1 1"/>
    <motor name="ear_r_pitch" joint="ear_r_pitch" ctrlrange="-1 1"/>
    <motor name="ear_r_roll" joint="ear_r_roll" ctrlrange="-1 1"/>
    <motor name="tail_pitch" joint="tail_pitch" ctrlrange="-3 3"/>
    <motor name="tail_yaw" joint="tail_yaw" ctrlrange="-3 3"/>
  </actuator>
</mujoco>
