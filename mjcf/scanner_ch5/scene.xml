<!-- Scene for viewing and stepping the scanner_ch5 device: the device file plus light and visual settings. -->
<mujoco model="scanner_ch5 scene">
  <include file="scanner_ch5.xml"/>
  <statistic center="0 0 0" extent="0.01"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>
  <worldbody>
    <light name="top" pos="0 0 0.05" dir="0 0 -1"/>
  </worldbody>
</mujoco>
