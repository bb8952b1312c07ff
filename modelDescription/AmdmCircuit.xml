<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="AmdmCircuit" guid="{9efee48c-d4a7-447b-ba50-0456a0762791}" description="Case C sensing circuit: AM/DM chain (carrier on the drive electrodes, TIA with parasitic capacitance, high-pass, square-law detector, low-pass) integrated at f_internal" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="AmdmCircuit" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="1/V"/>
    <Unit name="F"/>
    <Unit name="F/rad2"/>
    <Unit name="Hz"/>
    <Unit name="Ohm"/>
    <Unit name="V"/>
    <Unit name="V/s"/>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Warnings (fmi2Warning)"/>
    <Category name="logStatusError" description="Errors (fmi2Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi2Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.001" stepSize="1e-7"/>
  <ModelVariables>
    <ScalarVariable name="theta" valueReference="0" description="mirror tilt angle" causality="input" variability="continuous">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="1" description="mirror angular velocity (extrapolates theta inside a step)" causality="input" variability="continuous">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="v_drive" valueReference="2" description="drive voltage without the carrier" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="dv_drive" valueReference="3" description="rate of the drive voltage (extrapolates v_drive inside a step)" causality="input" variability="continuous">
      <Real start="0" unit="V/s"/>
    </ScalarVariable>
    <ScalarVariable name="V_c0" valueReference="4" description="carrier amplitude (Table 5.1: 6 V)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="f_c" valueReference="5" description="carrier frequency (Table 5.1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="500000" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="R_f" valueReference="6" description="TIA feedback resistance" causality="parameter" variability="fixed" initial="exact">
      <Real start="17860" unit="Ohm"/>
    </ScalarVariable>
    <ScalarVariable name="C_p" valueReference="7" description="parasitic capacitance in parallel with C_s (pads, wiring)" causality="parameter" variability="fixed" initial="exact">
      <Real start="2e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="profile" valueReference="0" description="capacitance profile: 1 sum of two Gaussians + Cb, 2 quadratic a_s*theta^2 + b_s (Eq. 85)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="C0" valueReference="8" description="main Gaussian amplitude (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="5.71e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta0" valueReference="9" description="main Gaussian width (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.2" unit="rad" min="1e-9"/>
    </ScalarVariable>
    <ScalarVariable name="C1" valueReference="10" description="second (narrow) Gaussian amplitude of a truth profile (SPEC 6.1); 0 for Table 5.2" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta1" valueReference="11" description="second Gaussian width" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.03" unit="rad" min="1e-9"/>
    </ScalarVariable>
    <ScalarVariable name="Cb" valueReference="12" description="capacitance bias (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="9.79e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="a_s" valueReference="13" description="quadratic profile curvature (profile 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-1.5e-9" unit="F/rad2"/>
    </ScalarVariable>
    <ScalarVariable name="b_s" valueReference="14" description="quadratic profile offset (profile 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.55e-11" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="f_hp" valueReference="15" description="high-pass cut-off (Butterworth): passes the carrier band f_c +- f_dr" causality="parameter" variability="fixed" initial="exact">
      <Real start="200000" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="n_hp" valueReference="1" description="high-pass order" causality="parameter" variability="fixed" initial="exact">
      <Integer start="6" min="1" max="8"/>
    </ScalarVariable>
    <ScalarVariable name="hp_bypass" valueReference="0" description="bypass the high-pass (to show what it removes)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="a_d" valueReference="16" description="square-law detector, linear coefficient: V_o3 = a_d*V_o2 + b_d*V_o2^2" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="b_d" valueReference="17" description="square-law detector, quadratic coefficient" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.1077" unit="1/V"/>
    </ScalarVariable>
    <ScalarVariable name="f_lp" valueReference="18" description="low-pass cut-off (Butterworth), just above the drive frequency" causality="parameter" variability="fixed" initial="exact">
      <Real start="40000" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="n_lp" valueReference="2" description="low-pass order" causality="parameter" variability="fixed" initial="exact">
      <Integer start="6" min="1" max="8"/>
    </ScalarVariable>
    <ScalarVariable name="lp_gain" valueReference="19" description="gain of the output stage (negative: inverting)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-2" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="v_offset" valueReference="20" description="output level shift of the output stage" causality="parameter" variability="fixed" initial="exact">
      <Real start="4.548" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="f_internal" valueReference="21" description="internal integration rate of the chain (&gt;= 20 MHz)" causality="parameter" variability="fixed" initial="exact">
      <Real start="20000000" unit="Hz" min="1000" max="10000000000"/>
    </ScalarVariable>
    <ScalarVariable name="input_order" valueReference="3" description="input extrapolation inside a step: 1 first order (theta_k + omega_k*s, SPEC 3.3), 2 second order (theta and v_drive accelerations from the previous step's omega and dv_drive inputs: no h-lag in the motion current)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="noise_sigma" valueReference="22" description="standard deviation of the output noise (R = 1.92e-4 V^2, section 5.4)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.013856" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="noise_corner" valueReference="23" description="1/f corner of the output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="adc_bits" valueReference="4" description="DAQ resolution: y_cap is quantised to LSB = 2*adc_range/2^adc_bits (0: no converter; default 16, the NI PCIe-6251 of section 5.4.1)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="16" min="0" max="32"/>
    </ScalarVariable>
    <ScalarVariable name="adc_range" valueReference="24" description="DAQ full scale +-adc_range (default 5 V: the PCIe-6251's smallest range holding case C's y_cap, 0 ... 4.6 V)" causality="parameter" variability="fixed" initial="exact">
      <Real start="5" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="5" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="device_seed" valueReference="6" description="fabricated device: 0 the parameters as given; any other value draws the electrodes' amplitudes, widths, centres and Cb (the same as MicroScannerPlant's of that seed) and C_p from the tolerances of mjcf/scanner_ch5/README.md" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="y_cap" valueReference="25" description="circuit output (low-pass), with noise, as the DAQ records it" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="v_o1" valueReference="26" description="TIA output" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="v_o2" valueReference="27" description="high-pass output" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="v_o3" valueReference="28" description="square-law detector output" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="adc_clipped" valueReference="7" description="samples the converter clipped so far (the first is logged as a warning)" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
