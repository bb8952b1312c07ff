<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PiezoStagePlant" guid="{581b3b99-521d-48f5-b802-16c5234e9593}" description="Case A plant: 6-DOF piezo micro-stage in MuJoCo (MJCF in resources/) with PZT drive forces applied between mj_step1 and mj_step2, off-axis coupling and compensation, and the on-stage MEMS gyroscope with its error model" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="PiezoStagePlant" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="1/K"/>
    <Unit name="Hz"/>
    <Unit name="V"/>
    <Unit name="V/Hz0.5"/>
    <Unit name="V/s"/>
    <Unit name="degC"/>
    <Unit name="m"/>
    <Unit name="m/s"/>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="rad/s/K"/>
    <Unit name="s"/>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Warnings (fmi2Warning)"/>
    <Category name="logStatusError" description="Errors (fmi2Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi2Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="1.6e-6"/>
  <ModelVariables>
    <ScalarVariable name="u_tilt_x" valueReference="0" description="representative PZT drive voltage of the X-tilt leg pair" causality="input" variability="continuous">
      <Real start="0" unit="V" min="-1000" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="u_tilt_y" valueReference="1" description="representative PZT drive voltage of the Y-tilt (main axis) leg pair" causality="input" variability="continuous">
      <Real start="0" unit="V" min="-1000" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="u_z" valueReference="2" description="PZT drive voltage common to the four legs (vertical mode)" causality="input" variability="continuous">
      <Real start="0" unit="V" min="-1000" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="temperature" valueReference="3" description="temperature of the IMU (changes the gyro scale factor and bias)" causality="input" variability="continuous">
      <Real start="22.9" unit="degC" min="-273.15" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="timestep" valueReference="4" description="MuJoCo timestep; 0 uses the MJCF's &lt;option timestep&gt; (1.6e-6 s, RK4); a communication step shorter than it is one step of its own length" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s" min="0" max="1e-5"/>
    </ScalarVariable>
    <ScalarVariable name="offaxis_compensation" valueReference="0" description="the stage's active off-axis compensation (leaves compensation_residual of the coupling)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="stiffness_scale" valueReference="5" description="scale of every flexure stiffness of this device against the MJCF's nominal one (manufacturing variation; the tilt frequency scales with its square root)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="1" min="0.5" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_rate" valueReference="6" description="gyro sample rate (its own clock, about 8 kHz)" causality="parameter" variability="fixed" initial="exact">
      <Real start="7994" unit="Hz" min="1" max="1000000"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_phase" valueReference="7" description="time of the first gyro sample" causality="parameter" variability="fixed" initial="exact">
      <Real start="3.7e-5" unit="s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_sf_x" valueReference="8" description="gyro scale factor of X at 22.9 degC (datasheet: 1 +- 3 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.012" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_sf_y" valueReference="9" description="gyro scale factor of Y at 22.9 degC (the calibrated axis)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_sf_z" valueReference="10" description="gyro scale factor of Z at 22.9 degC" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.991" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_sf_tc" valueReference="11" description="relative scale-factor change per kelvin (Table 3.6: -5.43 % for +12.8 K)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-0.0042414" unit="1/K"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_cross_xy" valueReference="12" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.006" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_cross_xz" valueReference="13" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-0.004" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_cross_yx" valueReference="14" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.008" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_cross_yz" valueReference="15" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.003" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_cross_zx" valueReference="16" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-0.005" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_cross_zy" valueReference="17" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.007" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_bias_x" valueReference="18" description="gyro bias of X at 22.9 degC (datasheet +- 5 dps)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.03665191429188092" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_bias_y" valueReference="19" description="gyro bias of Y at 22.9 degC" causality="parameter" variability="fixed" initial="exact">
      <Real start="-0.059341194567807204" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_bias_z" valueReference="20" description="gyro bias of Z at 22.9 degC" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.020943951023931952" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_bias_tc" valueReference="21" description="gyro bias change per kelvin (all axes)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00034906585039886593" unit="rad/s/K"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_noise" valueReference="22" description="gyro white noise per sample and axis (Table 3.1: 0.1 dps RMS)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0017453292519943296" unit="rad/s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_full_scale" valueReference="23" description="gyro saturation (+-2000 dps range); 0: none" causality="parameter" variability="fixed" initial="exact">
      <Real start="34.90658503988659" unit="rad/s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_lsb" valueReference="24" description="gyro quantisation step (16 bit over +-2000 dps); 0: none" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0010652644360316954" unit="rad/s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="0" description="seed of the gyro noise" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="device_seed" valueReference="1" description="fabricated device: 0 the MJCF's design; any other value draws one device from the design's tolerances (mjcf/piezo_stage/README.md: each joint's stiffness and damping, the inertia, the PZT gain, misalignment and leg mismatch); the same seed in ParallelPlateSensor gives that device's electrodes" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="amp_bandwidth" valueReference="25" description="PZT drive amplifier's -3 dB bandwidth, each of the three channels (first-order low-pass between the u_* command and the legs, with the stack's capacitive load; 0: an ideal amplifier)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="Hz" min="0" max="1000000000"/>
    </ScalarVariable>
    <ScalarVariable name="amp_noise" valueReference="26" description="PZT drive amplifier's white noise density, each channel on its own stream, referred to its output and filtered by its bandwidth (one sample per communication step at the input, sigma = amp_noise*sqrt(1/(2h)); 0: none)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V/Hz0.5" min="0" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="theta_x" valueReference="27" description="stage tilt about X (off axis)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="theta_y" valueReference="28" description="stage tilt about Y (main axis)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_x" valueReference="29" description="tilt rate about X" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="omega_y" valueReference="30" description="tilt rate about Y" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="z" valueReference="31" description="vertical displacement" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="v_z" valueReference="32" description="vertical velocity" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_x" valueReference="33" description="on-stage gyroscope, X axis (held sample)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_y" valueReference="34" description="on-stage gyroscope, Y axis (held sample)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="gyro_z" valueReference="35" description="on-stage gyroscope, Z axis (held sample)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="v_amp" valueReference="36" description="voltage on the main tilt (u_tilt_y) legs now: its amplifier's output (u_tilt_y itself when ideal), with its noise" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="dv_amp" valueReference="37" description="rate of the main tilt legs' voltage now (0 when ideal: the command is held): the source of the sensing circuit's drive feedthrough" causality="output" variability="continuous" initial="calculated">
      <Real unit="V/s"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
