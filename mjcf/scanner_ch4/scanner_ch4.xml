<!-- Electrostatic (parametrically resonant) micro-scanner of dissertation ch. 4 (case B).
     Equations, parameters and their sources: README.md in this folder. -->
<mujoco model="scanner_ch4">
  <compiler angle="radian" autolimits="true"/>
  <!-- RK4; the custom comb torque enters at every stage (the passive-force callback). No gravity (the hinge axis passes through the centre of mass), no
       contacts, and no automatic reset: a bad number must surface, not restart the run. -->
  <option timestep="1e-5" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <size memory="64K"/>

  <custom>
    <!-- drive comb capacitance C_dr(theta) = Cb + sum C_i exp(-((theta - c_i)/w_i)^2) [F, rad]:
         main finger-overlap term 7.5 pF / 0.1 rad and a broad fringe-field term 1.5 pF / 0.35 rad -->
    <numeric name="drive_C" data="7.5e-12 1.5e-12"/>
    <numeric name="drive_width" data="0.1 0.35"/>
    <numeric name="drive_center" data="0 0"/>
    <numeric name="drive_Cb" data="1.0e-12"/>
    <!-- separate sensing comb, maximum at the threshold angle theta_th = 0.0037 rad (Fig. 4.5b);
         biased at V_bias (FMU parameter, 10 V) it adds 1/2 C_s' V_bias^2 to the torque -->
    <numeric name="sense_C" data="2.0e-12"/>
    <numeric name="sense_width" data="0.05"/>
    <numeric name="sense_center" data="0.0037"/>
    <numeric name="sense_Cb" data="1.0e-12"/>
  </custom>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
  </default>

  <worldbody>
    <body name="mirror">
      <!-- J = 1e-12 kg m^2 (SPEC 5.1 feasible point); mass of a 2 x 2 mm x 100 um silicon plate
           (only the hinge inertia matters) -->
      <inertial pos="0 0 0" mass="9.3e-7" diaginertia="1e-12 6e-13 6e-13"/>
      <!-- k = J (2 pi 624.6)^2, b = 2 zeta J omega_n with zeta = 0.0066 (dissertation 4.4.2) -->
      <joint name="tilt" type="hinge" axis="1 0 0" stiffness="1.540152398444676e-05" damping="5.180310356580968e-11"/>
      <geom name="plate" type="box" size="1e-3 1e-3 5e-5" rgba="0.8 0.8 0.9 1"/>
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
