<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ParallelPlateSensor" instantiationToken="{dbac6bba-b366-fda9-0abe-d9e69623c656}" description="Case A sensing circuit: rotational parallel-plate capacitors (4 channels, single or dual axis) with DC transimpedance readout, feedthrough, temperature-dependent gap and seeded noise" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="ParallelPlateSensor" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi3Warning)"/>
    <Category name="logStatusError" description="Errors (fmi3Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi3Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="1.6e-6"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="theta_x" valueReference="1" description="off-axis tilt angle about X" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="theta_y" valueReference="2" description="main-axis tilt angle about Y" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="omega_x" valueReference="3" description="off-axis angular velocity" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="omega_y" valueReference="4" description="main-axis angular velocity" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="u_drive" valueReference="5" description="stage drive voltage (informational; the feedthrough uses du_drive)" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="du_drive" valueReference="6" description="rate of the drive voltage, source of the feedthrough k_ft*du_drive" causality="input" variability="continuous" unit="V/s" start="0"/>
    <Boolean name="bias_on" valueReference="7" description="sensing bias applied (false: only feedthrough and noise remain)" causality="input" variability="discrete" start="true"/>
    <Float64 name="temperature" valueReference="8" description="ambient temperature; changes the gap by dDn_dT per kelvin" causality="input" variability="continuous" unit="degC" min="-273.15" start="22.9"/>
    <Float64 name="D_n" valueReference="9" description="neutral gap between rotor and stator at 22.9 degC (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="1.92e-5"/>
    <Float64 name="dDn_dT" valueReference="10" description="gap change with temperature (default: 10 nm/K, differential expansion of the stage assembly; the dissertation gives none)" causality="parameter" variability="fixed" initial="exact" unit="m/K" start="1e-8"/>
    <Float64 name="eta" valueReference="11" description="effective readout gain -V_bias*R_s (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="V.s/F" start="-24075200"/>
    <Float64 name="W" valueReference="12" description="total width across the rotors (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.00278"/>
    <Float64 name="S_A" valueReference="13" description="width of the outer (large) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.0004"/>
    <Float64 name="S_B" valueReference="14" description="width of the inner (small) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.00032"/>
    <Float64 name="D_W" valueReference="15" description="distance between inner and outer stator (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.000195"/>
    <Float64 name="eps_r" valueReference="16" description="relative permittivity of the gap" causality="parameter" variability="fixed" initial="exact" unit="1" min="0" start="1"/>
    <Int32 name="axes" valueReference="17" description="capacitance model: 1 single axis (Eq. 46), 2 dual axis (Eq. 41-42)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="2"/>
    <Float64 name="k_ft" valueReference="18" description="drive feedthrough gain: y_ft = k_ft*du_drive, independent of the bias" causality="parameter" variability="fixed" initial="exact" unit="s" start="0"/>
    <Float64 name="noise_sigma" valueReference="19" description="standard deviation of the white output noise of each channel" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="0"/>
    <Float64 name="noise_corner" valueReference="20" description="1/f corner of each channel's output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="10"/>
    <Int32 name="adc_bits" valueReference="21" description="recording resolution: each y is quantised to LSB = 2*adc_range/2^adc_bits (0: none; default 13, the MSO-X 3024A's 8-bit ADC with 1024-period averaging: 8 + log2(sqrt(1024)) effective bits, the noise dithering it)" causality="parameter" variability="fixed" initial="exact" min="0" max="32" start="13"/>
    <Float64 name="adc_range" valueReference="22" description="recording full scale +-adc_range (default 8 mV: 2 mV/div over the scope's 8 divisions, holding case A's y of about +-4 mV)" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="0.008"/>
    <Int32 name="seed" valueReference="23" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact" min="0" start="1"/>
    <Int32 name="device_seed" valueReference="24" description="fabricated device: 0 the design; any other value draws each channel's gap, gain eta and feedthrough k_ft from the tolerances of mjcf/piezo_stage/README.md (the same device as PiezoStagePlant's of that seed)" causality="parameter" variability="fixed" initial="exact" min="0" start="0"/>
    <Float64 name="y_1A" valueReference="25" description="sensing voltage of channel 1A" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="y_1B" valueReference="26" description="sensing voltage of channel 1B" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="y_2A" valueReference="27" description="sensing voltage of channel 2A" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="y_2B" valueReference="28" description="sensing voltage of channel 2B" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="C_1A" valueReference="29" description="capacitance of channel 1A" causality="output" variability="continuous" initial="calculated" unit="F"/>
    <Float64 name="C_1B" valueReference="30" description="capacitance of channel 1B" causality="output" variability="continuous" initial="calculated" unit="F"/>
    <Float64 name="C_2A" valueReference="31" description="capacitance of channel 2A" causality="output" variability="continuous" initial="calculated" unit="F"/>
    <Float64 name="C_2B" valueReference="32" description="capacitance of channel 2B" causality="output" variability="continuous" initial="calculated" unit="F"/>
    <Int32 name="adc_clipped" valueReference="33" description="samples the converter clipped so far, all channels (the first is logged as a warning)" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="y" valueReference="34" description="sensing voltages of the four channels (y_1A, y_1B, y_2A, y_2B) as one array" causality="output" variability="continuous" initial="calculated" unit="V">
      <Dimension start="4"/>
    </Float64>
    <Float64 name="C" valueReference="35" description="capacitances of the four channels (C_1A, C_1B, C_2A, C_2B) as one array" causality="output" variability="continuous" initial="calculated" unit="F">
      <Dimension start="4"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="25"/>
    <Output valueReference="26"/>
    <Output valueReference="27"/>
    <Output valueReference="28"/>
    <Output valueReference="29"/>
    <Output valueReference="30"/>
    <Output valueReference="31"/>
    <Output valueReference="32"/>
    <Output valueReference="33"/>
    <Output valueReference="34"/>
    <Output valueReference="35"/>
    <InitialUnknown valueReference="25"/>
    <InitialUnknown valueReference="26"/>
    <InitialUnknown valueReference="27"/>
    <InitialUnknown valueReference="28"/>
    <InitialUnknown valueReference="29"/>
    <InitialUnknown valueReference="30"/>
    <InitialUnknown valueReference="31"/>
    <InitialUnknown valueReference="32"/>
    <InitialUnknown valueReference="33"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="35"/>
  </ModelStructure>
</fmiModelDescription>
