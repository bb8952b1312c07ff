<!-- Scene for viewing and stepping the piezo_stage device: the device file plus light and visual settings. -->
<mujoco model="piezo_stage scene">
  <include file="piezo_stage.xml"/>
  <statistic center="0 0 0" extent="0.01"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>
  <worldbody>
    <light name="top" pos="0 0 0.05" dir="0 0 -1"/>
  </worldbody>
</mujoco>
