<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ParallelPlateSensor" guid="{5febe0a0-ae8b-247a-1d4b-a64389e09856}" description="Case A sensing circuit: rotational parallel-plate capacitors (4 channels, single or dual axis) with DC transimpedance readout, feedthrough, temperature-dependent gap and seeded noise" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ParallelPlateSensor" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="F"/>
    <Unit name="Hz"/>
    <Unit name="V"/>
    <Unit name="V.s/F"/>
    <Unit name="V/s"/>
    <Unit name="degC"/>
    <Unit name="m"/>
    <Unit name="m/K"/>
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
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="1.6e-6"/>
  <ModelVariables>
    <ScalarVariable name="theta_x" valueReference="0" description="off-axis tilt angle about X" causality="input" variability="continuous">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="theta_y" valueReference="1" description="main-axis tilt angle about Y" causality="input" variability="continuous">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_x" valueReference="2" description="off-axis angular velocity" causality="input" variability="continuous">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="omega_y" valueReference="3" description="main-axis angular velocity" causality="input" variability="continuous">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="u_drive" valueReference="4" description="stage drive voltage (informational; the feedthrough uses du_drive)" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="du_drive" valueReference="5" description="rate of the drive voltage, source of the feedthrough k_ft*du_drive" causality="input" variability="continuous">
      <Real start="0" unit="V/s"/>
    </ScalarVariable>
    <ScalarVariable name="bias_on" valueReference="0" description="sensing bias applied (false: only feedthrough and noise remain)" causality="input" variability="discrete">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="temperature" valueReference="6" description="ambient temperature; changes the gap by dDn_dT per kelvin" causality="input" variability="continuous">
      <Real start="22.9" unit="degC" min="-273.15"/>
    </ScalarVariable>
    <ScalarVariable name="D_n" valueReference="7" description="neutral gap between rotor and stator at 22.9 degC (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.92e-5" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="dDn_dT" valueReference="8" description="gap change with temperature (default: 10 nm/K, differential expansion of the stage assembly; the dissertation gives none)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-8" unit="m/K"/>
    </ScalarVariable>
    <ScalarVariable name="eta" valueReference="9" description="effective readout gain -V_bias*R_s (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-24075200" unit="V.s/F"/>
    </ScalarVariable>
    <ScalarVariable name="W" valueReference="10" description="total width across the rotors (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00278" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="S_A" valueReference="11" description="width of the outer (large) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0004" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="S_B" valueReference="12" description="width of the inner (small) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00032" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="D_W" valueReference="13" description="distance between inner and outer stator (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.000195" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="eps_r" valueReference="14" description="relative permittivity of the gap" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="axes" valueReference="0" description="capacitance model: 1 single axis (Eq. 46), 2 dual axis (Eq. 41-42)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="2" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="k_ft" valueReference="15" description="drive feedthrough gain: y_ft = k_ft*du_drive, independent of the bias" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="noise_sigma" valueReference="16" description="standard deviation of the white output noise of each channel" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="noise_corner" valueReference="17" description="1/f corner of each channel's output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="adc_bits" valueReference="1" description="recording resolution: each y is quantised to LSB = 2*adc_range/2^adc_bits (0: none; default 13, the MSO-X 3024A's 8-bit ADC with 1024-period averaging: 8 + log2(sqrt(1024)) effective bits, the noise dithering it)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="13" min="0" max="32"/>
    </ScalarVariable>
    <ScalarVariable name="adc_range" valueReference="18" description="recording full scale +-adc_range (default 8 mV: 2 mV/div over the scope's 8 divisions, holding case A's y of about +-4 mV)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.008" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="2" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="device_seed" valueReference="3" description="fabricated device: 0 the design; any other value draws each channel's gap, gain eta and feedthrough k_ft from the tolerances of mjcf/piezo_stage/README.md (the same device as PiezoStagePlant's of that seed)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="y_1A" valueReference="19" description="sensing voltage of channel 1A" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_1B" valueReference="20" description="sensing voltage of channel 1B" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_2A" valueReference="21" description="sensing voltage of channel 2A" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_2B" valueReference="22" description="sensing voltage of channel 2B" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="C_1A" valueReference="23" description="capacitance of channel 1A" causality="output" variability="continuous" initial="calculated">
      <Real unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="C_1B" valueReference="24" description="capacitance of channel 1B" causality="output" variability="continuous" initial="calculated">
      <Real unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="C_2A" valueReference="25" description="capacitance of channel 2A" causality="output" variability="continuous" initial="calculated">
      <Real unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="C_2B" valueReference="26" description="capacitance of channel 2B" causality="output" variability="continuous" initial="calculated">
      <Real unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="adc_clipped" valueReference="4" description="samples the converter clipped so far, all channels (the first is logged as a warning)" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
