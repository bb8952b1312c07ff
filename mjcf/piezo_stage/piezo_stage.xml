<!-- 6-DOF piezoelectric micro-stage with the on-stage MEMS IMU of dissertation ch. 3 (case A).
     Equations, parameters and their sources: README.md in this folder. -->
<mujoco model="piezo_stage">
  <compiler angle="radian" autolimits="true"/>
  <!-- RK4 at the estimator's sample period 1/625 kHz: the step the convergence test
       (plant-models/tests/convergence.rs) accepts; the PZT forcing enters at every RK4 stage -->
  <option timestep="1.6e-6" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <size memory="64K"/>

  <custom>
    <!-- PZT legs: force per volt and leg g [N/V] at lever arm a [m]; g = b_c I_yy / (2 a cos psi)
         gives b_c = 3782.5 rad/s^2/V on the main tilt mode (Table 3.3) -->
    <numeric name="pzt_gain" data="4.377768381634451e-04"/>
    <numeric name="pzt_arm" data="3.5e-3"/>
    <!-- off-axis coupling: the Y-tilt leg pair is misaligned by psi about Z (2 % of its torque
         acts about X) and its two legs differ in gain by +-delta (a vertical force) -->
    <numeric name="pzt_misalignment" data="0.02"/>
    <numeric name="pzt_gain_mismatch" data="0.01"/>
    <!-- the stage's active off-axis compensation leaves this fraction of the coupling -->
    <numeric name="compensation_residual" data="0.03"/>
  </custom>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
  </default>

  <worldbody>
    <body name="stage">
      <!-- moving assembly (plate, IMU, leg caps) about its centre of mass: 0.12 g,
           I_xx = I_yy = m L^2/12 for L = 9 mm, I_zz ~ I_xx + I_yy -->
      <inertial pos="0 0 0" mass="1.2e-4" diaginertia="8.1e-10 8.1e-10 1.6e-9"/>
      <!-- one joint per mode, stiffness k = M w^2 and damping b = 2 zeta M w with zeta = 0.005:
           x, y 3000 Hz and rz 2500 Hz (in-plane, our choice), z 1002 Hz, rx 1716.0 Hz,
           ry 1714.5 Hz (Table 3.3) -->
      <joint name="x" type="slide" axis="1 0 0" stiffness="42636.691012706026" damping="0.022619467105846513"/>
      <joint name="y" type="slide" axis="0 1 0" stiffness="42636.691012706026" damping="0.022619467105846513"/>
      <joint name="z" type="slide" axis="0 0 1" stiffness="4756.378702613433" damping="0.007554902013352735"/>
      <joint name="rx" type="hinge" axis="1 0 0" stiffness="0.09416279100803315" damping="8.733376249567337e-08"/>
      <joint name="ry" type="hinge" axis="0 1 0" stiffness="0.09399824269344917" damping="8.725742179419114e-08"/>
      <joint name="rz" type="hinge" axis="0 0 1" stiffness="0.39478417604357435" damping="2.5132741228718345e-07"/>
      <geom name="plate" type="box" size="4.5e-3 4.5e-3 2.5e-4" rgba="0.6 0.6 0.65 1"/>
      <!-- the IMU package (3 x 3 x 0.9 mm) on the plate; its mass is part of the inertial above -->
      <body name="imu" pos="0 0 7e-4">
        <geom name="imu_package" type="box" size="1.5e-3 1.5e-3 4.5e-4" mass="0" rgba="0.1 0.1 0.1 1"/>
        <site name="imu"/>
      </body>
    </body>
  </worldbody>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
  </sensor>

  <keyframe>
    <key name="rest" qpos="0 0 0 0 0 0" qvel="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
