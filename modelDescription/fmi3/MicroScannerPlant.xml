<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="MicroScannerPlant" instantiationToken="{fba84119-7f1e-42ec-87cb-fce2796de05b}" description="Cases B and C plant: electrostatic parametric micro-scanner in MuJoCo (MJCF in resources/) with the comb torque 1/2 dC/dtheta V^2 applied between mj_step1 and mj_step2" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="MicroScannerPlant" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="F"/>
    <Unit name="Hz"/>
    <Unit name="K"/>
    <Unit name="N.m"/>
    <Unit name="V"/>
    <Unit name="V/Hz0.5"/>
    <Unit name="V/s"/>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="s"/>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Warnings (fmi3Warning)"/>
    <Category name="logStatusError" description="Errors (fmi3Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi3Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="2e-6"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="v_drive" valueReference="1" description="drive voltage on the comb electrodes at the start of the step" causality="input" variability="continuous" unit="V" min="-10000" max="10000" start="0"/>
    <Float64 name="dv_drive" valueReference="2" description="rate of the drive voltage over the step (first-order hold; 0 holds v_drive)" causality="input" variability="continuous" unit="V/s" min="-1000000000000" max="1000000000000" start="0"/>
    <String name="model" valueReference="3" description="device folder under resources/ (the MJCF): scanner_ch4 (case B) or scanner_ch5 (case C)" causality="parameter" variability="fixed" initial="exact">
      <Start value="scanner_ch4"/>
    </String>
    <Float64 name="theta_start" valueReference="4" description="initial tilt angle" causality="parameter" variability="fixed" initial="exact" unit="rad" min="-1" max="1" start="0"/>
    <Float64 name="omega_start" valueReference="5" description="initial angular velocity" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="-100000" max="100000" start="0"/>
    <Float64 name="timestep" valueReference="6" description="MuJoCo timestep; 0 uses the MJCF's &lt;option timestep&gt; (scanner_ch4 1e-5 s, scanner_ch5 1e-7 s, RK4); a communication step shorter than it is one step of its own length" causality="parameter" variability="fixed" initial="exact" unit="s" min="0" max="1e-5" start="0"/>
    <Float64 name="V_bias" valueReference="7" description="DC bias of the separate sensing comb (scanner_ch4); scanner_ch5 senses through the drive electrodes and has none, the value is not used" causality="parameter" variability="fixed" initial="exact" unit="V" min="-1000" max="1000" start="10"/>
    <Float64 name="V_carrier" valueReference="8" description="amplitude of a carrier far above the mechanics on the drive electrodes (case C: 6 V at 500 kHz); adds V_carrier^2/2 to V^2" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" max="1000" start="0"/>
    <Float64 name="T_noise" valueReference="9" description="temperature of the thermal (Brownian) torque noise of the hinge damping; 0 switches it off" causality="parameter" variability="fixed" initial="exact" unit="K" min="0" max="10000" start="300"/>
    <Int32 name="seed" valueReference="10" description="seed of the thermal noise" causality="parameter" variability="fixed" initial="exact" min="0" start="1"/>
    <Int32 name="device_seed" valueReference="11" description="fabricated device: 0 the MJCF's design; any other value draws one device from the design's tolerances (mjcf/&lt;model&gt;/README.md: stiffness, damping, inertia, both combs' amplitudes, widths, centres and bases, the sensing comb's asymmetry), the same device as the circuit FMU's of that seed" causality="parameter" variability="fixed" initial="exact" min="0" start="0"/>
    <Float64 name="amp_bandwidth" valueReference="12" description="drive amplifier's -3 dB bandwidth (first-order low-pass between the v_drive command and the electrodes; 0: an ideal amplifier)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" max="1000000000" start="0"/>
    <Float64 name="amp_noise" valueReference="13" description="drive amplifier's white noise density, referred to its output and filtered by its bandwidth (one sample per communication step at the input, sigma = amp_noise*sqrt(1/(2h)); 0: none)" causality="parameter" variability="fixed" initial="exact" unit="V/Hz0.5" min="0" max="1000" start="0"/>
    <Float64 name="theta" valueReference="14" description="tilt angle" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega" valueReference="15" description="angular velocity" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="torque" valueReference="16" description="electrostatic torque at the current angle and v_drive (drive comb, sensing-comb bias, carrier; without the thermal noise)" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Float64 name="C_drive" valueReference="17" description="drive-electrode capacitance at the current angle" causality="output" variability="continuous" initial="calculated" unit="F"/>
    <Float64 name="v_amp" valueReference="18" description="voltage on the drive electrodes now: the amplifier's output (v_drive itself when ideal), with its noise" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="dv_amp" valueReference="19" description="rate of the electrode voltage now (dv_drive when ideal): the source of a sensing circuit's drive feedthrough" causality="output" variability="continuous" initial="calculated" unit="V/s"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="14"/>
    <Output valueReference="15"/>
    <Output valueReference="16"/>
    <Output valueReference="17"/>
    <Output valueReference="18"/>
    <Output valueReference="19"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="15"/>
    <InitialUnknown valueReference="16"/>
    <InitialUnknown valueReference="17"/>
    <InitialUnknown valueReference="18"/>
    <InitialUnknown valueReference="19"/>
  </ModelStructure>
</fmiModelDescription>
