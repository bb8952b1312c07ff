<!-- Electrostatic endomicroscope scanner of dissertation ch. 5 (case C): drive and sense share
     the electrodes. Equations, parameters and the truth-profile choice: README.md here. -->
<mujoco model="scanner_ch5">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="1e-8" integrator="Euler" gravity="0 0 0">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <size memory="64K"/>

  <custom>
    <!-- truth capacitance C_s(theta) = Cb + C1 exp(-(theta/w1)^2) + C2 exp(-(theta/w2)^2):
         narrow finger-tip term 3 pF / 0.03 rad, broad overlap term 3 pF / 0.2 rad,
         Cb = 9.79 pF (Table 5.2 parasitic). Why not Table 5.2's single Gaussian: README. -->
    <numeric name="drive_C" data="3e-12 3e-12"/>
    <numeric name="drive_width" data="0.03 0.2"/>
    <numeric name="drive_center" data="0 0"/>
    <numeric name="drive_Cb" data="9.79e-12"/>
  </custom>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
  </default>

  <worldbody>
    <body name="mirror">
      <!-- J = 1.15e-14 kg m^2 (Table 5.2); mass of a 1 mm x 1 mm x 20 um silicon plate -->
      <inertial pos="0 0 0" mass="4.66e-8" diaginertia="1.15e-14 6e-15 6e-15"/>
      <!-- k = 1.10e-4 N m, b_v = 5.95e-12 N m s (Table 5.2): fn = 15.566 kHz, zeta = 0.002645 -->
      <joint name="tilt" type="hinge" axis="1 0 0" stiffness="1.10e-4" damping="5.95e-12"/>
      <geom name="plate" type="box" size="5e-4 5e-4 1e-5" rgba="0.8 0.8 0.9 1"/>
      <site name="mirror_center"/>
    </body>
  </worldbody>

  <sensor>
    <jointpos name="theta" joint="tilt"/>
    <jointvel name="omega" joint="tilt"/>
  </sensor>

  <keyframe>
    <key name="rest" qpos="0" qvel="0"/>
  </keyframe>
</mujoco>
