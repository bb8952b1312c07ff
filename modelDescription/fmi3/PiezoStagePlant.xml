<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="PiezoStagePlant" instantiationToken="{8e3263bb-bd27-3989-63ab-e37eb3c467cd}" description="Case A plant: 6-DOF piezo micro-stage in MuJoCo (MJCF in resources/) with PZT drive forces applied between mj_step1 and mj_step2, off-axis coupling and compensation, and the on-stage MEMS gyroscope with its error model" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="PiezoStagePlant" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi3Warning)"/>
    <Category name="logStatusError" description="Errors (fmi3Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi3Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="1.6e-6"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="u_tilt_x" valueReference="1" description="representative PZT drive voltage of the X-tilt leg pair" causality="input" variability="continuous" unit="V" min="-1000" max="1000" start="0"/>
    <Float64 name="u_tilt_y" valueReference="2" description="representative PZT drive voltage of the Y-tilt (main axis) leg pair" causality="input" variability="continuous" unit="V" min="-1000" max="1000" start="0"/>
    <Float64 name="u_z" valueReference="3" description="PZT drive voltage common to the four legs (vertical mode)" causality="input" variability="continuous" unit="V" min="-1000" max="1000" start="0"/>
    <Float64 name="temperature" valueReference="4" description="temperature of the IMU (changes the gyro scale factor and bias)" causality="input" variability="continuous" unit="degC" min="-273.15" max="1000" start="22.9"/>
    <Float64 name="timestep" valueReference="5" description="MuJoCo timestep; 0 uses the MJCF's &lt;option timestep&gt; (1.6e-6 s, RK4); a communication step shorter than it is one step of its own length" causality="parameter" variability="fixed" initial="exact" unit="s" min="0" max="1e-5" start="0"/>
    <Boolean name="offaxis_compensation" valueReference="6" description="the stage's active off-axis compensation (leaves compensation_residual of the coupling)" causality="parameter" variability="fixed" initial="exact" start="true"/>
    <Float64 name="stiffness_scale" valueReference="7" description="scale of every flexure stiffness of this device against the MJCF's nominal one (manufacturing variation; the tilt frequency scales with its square root)" causality="parameter" variability="fixed" initial="exact" unit="1" min="0.5" max="2" start="1"/>
    <Float64 name="gyro_rate" valueReference="8" description="gyro sample rate (its own clock, about 8 kHz)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="1" max="1000000" start="7994"/>
    <Float64 name="gyro_phase" valueReference="9" description="time of the first gyro sample" causality="parameter" variability="fixed" initial="exact" unit="s" min="0" start="3.7e-5"/>
    <Float64 name="gyro_sf_x" valueReference="10" description="gyro scale factor of X at 22.9 degC (datasheet: 1 +- 3 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="1.012"/>
    <Float64 name="gyro_sf_y" valueReference="11" description="gyro scale factor of Y at 22.9 degC (the calibrated axis)" causality="parameter" variability="fixed" initial="exact" unit="1" start="1"/>
    <Float64 name="gyro_sf_z" valueReference="12" description="gyro scale factor of Z at 22.9 degC" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.991"/>
    <Float64 name="gyro_sf_tc" valueReference="13" description="relative scale-factor change per kelvin (Table 3.6: -5.43 % for +12.8 K)" causality="parameter" variability="fixed" initial="exact" unit="1/K" start="-0.0042414"/>
    <Float64 name="gyro_cross_xy" valueReference="14" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.006"/>
    <Float64 name="gyro_cross_xz" valueReference="15" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="-0.004"/>
    <Float64 name="gyro_cross_yx" valueReference="16" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.008"/>
    <Float64 name="gyro_cross_yz" valueReference="17" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.003"/>
    <Float64 name="gyro_cross_zx" valueReference="18" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="-0.005"/>
    <Float64 name="gyro_cross_zy" valueReference="19" description="gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.007"/>
    <Float64 name="gyro_bias_x" valueReference="20" description="gyro bias of X at 22.9 degC (datasheet +- 5 dps)" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0.03665191429188092"/>
    <Float64 name="gyro_bias_y" valueReference="21" description="gyro bias of Y at 22.9 degC" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="-0.059341194567807204"/>
    <Float64 name="gyro_bias_z" valueReference="22" description="gyro bias of Z at 22.9 degC" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0.020943951023931952"/>
    <Float64 name="gyro_bias_tc" valueReference="23" description="gyro bias change per kelvin (all axes)" causality="parameter" variability="fixed" initial="exact" unit="rad/s/K" start="0.00034906585039886593"/>
    <Float64 name="gyro_noise" valueReference="24" description="gyro white noise per sample and axis (Table 3.1: 0.1 dps RMS)" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="0" start="0.0017453292519943296"/>
    <Float64 name="gyro_full_scale" valueReference="25" description="gyro saturation (+-2000 dps range); 0: none" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="0" start="34.90658503988659"/>
    <Float64 name="gyro_lsb" valueReference="26" description="gyro quantisation step (16 bit over +-2000 dps); 0: none" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="0" start="0.0010652644360316954"/>
    <Int32 name="seed" valueReference="27" description="seed of the gyro noise" causality="parameter" variability="fixed" initial="exact" min="0" start="1"/>
    <Int32 name="device_seed" valueReference="28" description="fabricated device: 0 the MJCF's design; any other value draws one device from the design's tolerances (mjcf/piezo_stage/README.md: each joint's stiffness and damping, the inertia, the PZT gain, misalignment and leg mismatch); the same seed in ParallelPlateSensor gives that device's electrodes" causality="parameter" variability="fixed" initial="exact" min="0" start="0"/>
    <Float64 name="amp_bandwidth" valueReference="29" description="PZT drive amplifier's -3 dB bandwidth, each of the three channels (first-order low-pass between the u_* command and the legs, with the stack's capacitive load; 0: an ideal amplifier)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" max="1000000000" start="0"/>
    <Float64 name="amp_noise" valueReference="30" description="PZT drive amplifier's white noise density, each channel on its own stream, referred to its output and filtered by its bandwidth (one sample per communication step at the input, sigma = amp_noise*sqrt(1/(2h)); 0: none)" causality="parameter" variability="fixed" initial="exact" unit="V/Hz0.5" min="0" max="1000" start="0"/>
    <Float64 name="theta_x" valueReference="31" description="stage tilt about X (off axis)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="theta_y" valueReference="32" description="stage tilt about Y (main axis)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega_x" valueReference="33" description="tilt rate about X" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="omega_y" valueReference="34" description="tilt rate about Y" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="z" valueReference="35" description="vertical displacement" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="v_z" valueReference="36" description="vertical velocity" causality="output" variability="continuous" initial="calculated" unit="m/s"/>
    <Float64 name="gyro_x" valueReference="37" description="on-stage gyroscope, X axis (held sample)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="gyro_y" valueReference="38" description="on-stage gyroscope, Y axis (held sample)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="gyro_z" valueReference="39" description="on-stage gyroscope, Z axis (held sample)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="v_amp" valueReference="40" description="voltage on the main tilt (u_tilt_y) legs now: its amplifier's output (u_tilt_y itself when ideal), with its noise" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="dv_amp" valueReference="41" description="rate of the main tilt legs' voltage now (0 when ideal: the command is held): the source of the sensing circuit's drive feedthrough" causality="output" variability="continuous" initial="calculated" unit="V/s"/>
    <Float64 name="gyro" valueReference="42" description="on-stage gyroscope, X, Y and Z axes (gyro_x, gyro_y, gyro_z) as one array" causality="output" variability="continuous" initial="calculated" unit="rad/s">
      <Dimension start="3"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="31"/>
    <Output valueReference="32"/>
    <Output valueReference="33"/>
    <Output valueReference="34"/>
    <Output valueReference="35"/>
    <Output valueReference="36"/>
    <Output valueReference="37"/>
    <Output valueReference="38"/>
    <Output valueReference="39"/>
    <Output valueReference="40"/>
    <Output valueReference="41"/>
    <Output valueReference="42"/>
    <InitialUnknown valueReference="31"/>
    <InitialUnknown valueReference="32"/>
    <InitialUnknown valueReference="33"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="35"/>
    <InitialUnknown valueReference="36"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="38"/>
    <InitialUnknown valueReference="39"/>
    <InitialUnknown valueReference="40"/>
    <InitialUnknown valueReference="41"/>
    <InitialUnknown valueReference="42"/>
  </ModelStructure>
</fmiModelDescription>
