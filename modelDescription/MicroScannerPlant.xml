<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="MicroScannerPlant" guid="{2a9ba90d-645e-28de-b48e-67077b419f6f}" description="Cases B and C plant: electrostatic parametric micro-scanner in MuJoCo (MJCF in resources/) with the comb torque 1/2 dC/dtheta V^2 applied between mj_step1 and mj_step2" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="MicroScannerPlant" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi2Warning)"/>
    <Category name="logStatusError" description="Errors (fmi2Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi2Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="2e-6"/>
  <ModelVariables>
    <ScalarVariable name="v_drive" valueReference="0" description="drive voltage on the comb electrodes at the start of the step" causality="input" variability="continuous">
      <Real start="0" unit="V" min="-10000" max="10000"/>
    </ScalarVariable>
    <ScalarVariable name="dv_drive" valueReference="1" description="rate of the drive voltage over the step (first-order hold; 0 holds v_drive)" causality="input" variability="continuous">
      <Real start="0" unit="V/s" min="-1000000000000" max="1000000000000"/>
    </ScalarVariable>
    <ScalarVariable name="model" valueReference="0" description="device folder under resources/ (the MJCF): scanner_ch4 (case B) or scanner_ch5 (case C)" causality="parameter" variability="fixed" initial="exact">
      <String start="scanner_ch4"/>
    </ScalarVariable>
    <ScalarVariable name="theta_start" valueReference="2" description="initial tilt angle" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad" min="-1" max="1"/>
    </ScalarVariable>
    <ScalarVariable name="omega_start" valueReference="3" description="initial angular velocity" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad/s" min="-100000" max="100000"/>
    </ScalarVariable>
    <ScalarVariable name="timestep" valueReference="4" description="MuJoCo timestep; 0 uses the MJCF's &lt;option timestep&gt; (scanner_ch4 1e-5 s, scanner_ch5 1e-7 s, RK4); a communication step shorter than it is one step of its own length" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s" min="0" max="1e-5"/>
    </ScalarVariable>
    <ScalarVariable name="V_bias" valueReference="5" description="DC bias of the separate sensing comb (scanner_ch4); scanner_ch5 senses through the drive electrodes and has none, the value is not used" causality="parameter" variability="fixed" initial="exact">
      <Real start="10" unit="V" min="-1000" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="V_carrier" valueReference="6" description="amplitude of a carrier far above the mechanics on the drive electrodes (case C: 6 V at 500 kHz); adds V_carrier^2/2 to V^2" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V" min="0" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="T_noise" valueReference="7" description="temperature of the thermal (Brownian) torque noise of the hinge damping; 0 switches it off" causality="parameter" variability="fixed" initial="exact">
      <Real start="300" unit="K" min="0" max="10000"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="0" description="seed of the thermal noise" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="device_seed" valueReference="1" description="fabricated device: 0 the MJCF's design; any other value draws one device from the design's tolerances (mjcf/&lt;model&gt;/README.md: stiffness, damping, inertia, both combs' amplitudes, widths, centres and bases, the sensing comb's asymmetry), the same device as the circuit FMU's of that seed" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="amp_bandwidth" valueReference="8" description="drive amplifier's -3 dB bandwidth (first-order low-pass between the v_drive command and the electrodes; 0: an ideal amplifier)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="Hz" min="0" max="1000000000"/>
    </ScalarVariable>
    <ScalarVariable name="amp_noise" valueReference="9" description="drive amplifier's white noise density, referred to its output and filtered by its bandwidth (one sample per communication step at the input, sigma = amp_noise*sqrt(1/(2h)); 0: none)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V/Hz0.5" min="0" max="1000"/>
    </ScalarVariable>
    <ScalarVariable name="theta" valueReference="10" description="tilt angle" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="11" description="angular velocity" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="torque" valueReference="12" description="electrostatic torque at the current angle and v_drive (drive comb, sensing-comb bias, carrier; without the thermal noise)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="C_drive" valueReference="13" description="drive-electrode capacitance at the current angle" causality="output" variability="continuous" initial="calculated">
      <Real unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="v_amp" valueReference="14" description="voltage on the drive electrodes now: the amplifier's output (v_drive itself when ideal), with its noise" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="dv_amp" valueReference="15" description="rate of the electrode voltage now (dv_drive when ideal): the source of a sensing circuit's drive feedthrough" causality="output" variability="continuous" initial="calculated">
      <Real unit="V/s"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
