<!-- Electrostatic endomicroscope scanner of dissertation ch. 5 (case C): drive and sense share
     the electrodes. Equations, parameters and the truth-profile choice: README.md here. -->
<mujoco model="scanner_ch5">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="1e-7" integrator="RK4" gravity="0 0 0">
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
    <!-- Table 5.2's k as the dissertation identified it: the spring constant of a linear fit to
         a ring-down under a constant bias on these electrodes (section 5.4.2; Table 5.1's
         V_bias = 23.76 V), i.e. the EFFECTIVE stiffness, electrostatic stiffening included.
         The joint below carries the mechanical stiffness derived from it. -->
    <numeric name="identified_k" data="1.10e-4"/>
    <numeric name="identified_bias" data="23.76"/>
  </custom>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
  </default>

  <worldbody>
    <body name="mirror">
      <!-- J = 1.15e-14 kg m^2 (Table 5.2); mass of a 1 mm x 1 mm x 20 um silicon plate -->
      <inertial pos="0 0 0" mass="4.66e-8" diaginertia="1.15e-14 6e-15 6e-15"/>
      <!-- mechanical stiffness k_mech = identified_k - identified_bias^2 * sum_i drive_C[i]/drive_width[i]^2
             = 1.10e-4 - 23.76^2 * (3e-12/0.03^2 + 3e-12/0.2^2)
             = 1.10e-4 - 564.5376 * 3.408333e-9 = 1.10e-4 - 1.92413232e-6 = 1.0807586768e-4 N m
           (sum_i C_i/w_i^2 = -C''(0)/2 is the small-angle stiffness per V^2 of the comb torque
           C'(theta) V^2 / 2 of the profile above; change the profile and this number together).
           Under the 23.76 V bias the mode is Table 5.2's: sqrt(1.10e-4/J)/2pi = 15565.66 Hz;
           mechanically fn = 15428.92 Hz, zeta = b/(2 sqrt(k_mech J)) = 0.0026685.
           b_v = 5.95e-12 N m s (Table 5.2). Why: README.md. -->
      <joint name="tilt" type="hinge" axis="1 0 0" stiffness="1.0807586768e-4" damping="5.95e-12"/>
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
