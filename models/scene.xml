<!-- Viewing scene: the 6th-order plant with light, a floor grid and a side camera.
     Open with `python -m mujoco.viewer --mjcf models/scene.xml`; the simulator itself loads
     engine_gimbal.xml directly. -->
<mujoco model="engine_gimbal_scene">
  <include file="engine_gimbal.xml"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-10"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" width="512" height="512" mark="edge" markrgb="0.8 0.8 0.8"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -3 3" dir="0 1 -1" directional="true"/>
    <geom name="floor" type="plane" size="4 4 0.05" pos="0 0 -3.2" material="grid" contype="0" conaffinity="0"/>
    <camera name="side" pos="0.3 -5.5 -0.8" xyaxes="1 0 0 0 0.2 1"/>
  </worldbody>
</mujoco>
