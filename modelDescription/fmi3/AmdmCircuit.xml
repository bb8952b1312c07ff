<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="AmdmCircuit" instantiationToken="{2ecced3f-6bbb-a700-a6ed-bf49c9566b90}" description="Case C sensing circuit: AM/DM chain (carrier on the drive electrodes, TIA with parasitic capacitance, high-pass, square-law detector, low-pass) integrated at f_internal" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="AmdmCircuit" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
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
    <Unit name="s"/>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Warnings (fmi3Warning)"/>
    <Category name="logStatusError" description="Errors (fmi3Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi3Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.001" stepSize="1e-7"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="theta" valueReference="1" description="mirror tilt angle" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="omega" valueReference="2" description="mirror angular velocity (extrapolates theta inside a step)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="v_drive" valueReference="3" description="drive voltage without the carrier" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="dv_drive" valueReference="4" description="rate of the drive voltage (extrapolates v_drive inside a step)" causality="input" variability="continuous" unit="V/s" start="0"/>
    <Float64 name="V_c0" valueReference="5" description="carrier amplitude (Table 5.1: 6 V)" causality="parameter" variability="fixed" initial="exact" unit="V" start="6"/>
    <Float64 name="f_c" valueReference="6" description="carrier frequency (Table 5.1)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="500000"/>
    <Float64 name="R_f" valueReference="7" description="TIA feedback resistance" causality="parameter" variability="fixed" initial="exact" unit="Ohm" start="17860"/>
    <Float64 name="C_p" valueReference="8" description="parasitic capacitance in parallel with C_s (pads, wiring)" causality="parameter" variability="fixed" initial="exact" unit="F" start="2e-12"/>
    <Int32 name="profile" valueReference="9" description="capacitance profile: 1 sum of two Gaussians + Cb, 2 quadratic a_s*theta^2 + b_s (Eq. 85)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="C0" valueReference="10" description="main Gaussian amplitude (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="F" start="5.71e-12"/>
    <Float64 name="theta0" valueReference="11" description="main Gaussian width (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="rad" min="1e-9" start="0.2"/>
    <Float64 name="C1" valueReference="12" description="second (narrow) Gaussian amplitude of a truth profile (SPEC 6.1); 0 for Table 5.2" causality="parameter" variability="fixed" initial="exact" unit="F" start="0"/>
    <Float64 name="theta1" valueReference="13" description="second Gaussian width" causality="parameter" variability="fixed" initial="exact" unit="rad" min="1e-9" start="0.03"/>
    <Float64 name="Cb" valueReference="14" description="capacitance bias (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="F" start="9.79e-12"/>
    <Float64 name="a_s" valueReference="15" description="quadratic profile curvature (profile 2)" causality="parameter" variability="fixed" initial="exact" unit="F/rad2" start="-1.5e-9"/>
    <Float64 name="b_s" valueReference="16" description="quadratic profile offset (profile 2)" causality="parameter" variability="fixed" initial="exact" unit="F" start="1.55e-11"/>
    <Float64 name="f_hp" valueReference="17" description="high-pass cut-off (Butterworth): passes the carrier band f_c +- f_dr" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="200000"/>
    <Int32 name="n_hp" valueReference="18" description="high-pass order" causality="parameter" variability="fixed" initial="exact" min="1" max="8" start="6"/>
    <Boolean name="hp_bypass" valueReference="19" description="bypass the high-pass (to show what it removes)" causality="parameter" variability="fixed" initial="exact" start="false"/>
    <Float64 name="a_d" valueReference="20" description="square-law detector, linear coefficient: V_o3 = a_d*V_o2 + b_d*V_o2^2" causality="parameter" variability="fixed" initial="exact" unit="1" start="0.5"/>
    <Float64 name="b_d" valueReference="21" description="square-law detector, quadratic coefficient" causality="parameter" variability="fixed" initial="exact" unit="1/V" start="0.1077"/>
    <Float64 name="f_lp" valueReference="22" description="low-pass cut-off (Butterworth), just above the drive frequency" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="40000"/>
    <Int32 name="n_lp" valueReference="23" description="low-pass order" causality="parameter" variability="fixed" initial="exact" min="1" max="8" start="6"/>
    <Float64 name="lp_gain" valueReference="24" description="gain of the output stage (negative: inverting)" causality="parameter" variability="fixed" initial="exact" unit="1" start="-2"/>
    <Float64 name="v_offset" valueReference="25" description="output level shift of the output stage" causality="parameter" variability="fixed" initial="exact" unit="V" start="4.548"/>
    <Float64 name="f_internal" valueReference="26" description="internal integration rate of the chain (&gt;= 20 MHz)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="1000" max="10000000000" start="20000000"/>
    <Int32 name="input_order" valueReference="27" description="input extrapolation inside a step: 1 first order (theta_k + omega_k*s, SPEC 3.3), 2 second order (theta and v_drive accelerations from the previous step's omega and dv_drive inputs: no h-lag in the motion current)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="noise_sigma" valueReference="28" description="standard deviation of the output noise (R = 1.92e-4 V^2, section 5.4)" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="0.013856"/>
    <Float64 name="noise_corner" valueReference="29" description="1/f corner of the output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="10"/>
    <Int32 name="adc_bits" valueReference="30" description="DAQ resolution: y_cap is quantised to LSB = 2*adc_range/2^adc_bits (0: no converter; default 16, the NI PCIe-6251 of section 5.4.1)" causality="parameter" variability="fixed" initial="exact" min="0" max="32" start="16"/>
    <Float64 name="adc_range" valueReference="31" description="DAQ full scale +-adc_range (default 5 V: the PCIe-6251's smallest range holding case C's y_cap, 0 ... 4.6 V)" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="5"/>
    <Int32 name="seed" valueReference="32" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact" min="0" start="1"/>
    <Int32 name="device_seed" valueReference="33" description="fabricated device: 0 the parameters as given; any other value draws the electrodes' amplitudes, widths, centres and Cb (the same as MicroScannerPlant's of that seed) and C_p from the tolerances of mjcf/scanner_ch5/README.md" causality="parameter" variability="fixed" initial="exact" min="0" start="0"/>
    <Float64 name="y_cap" valueReference="34" description="circuit output (low-pass), with noise, as the DAQ records it" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="v_o1" valueReference="35" description="TIA output" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="v_o2" valueReference="36" description="high-pass output" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="v_o3" valueReference="37" description="square-law detector output" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Int32 name="adc_clipped" valueReference="38" description="samples the converter clipped so far (the first is logged as a warning)" causality="output" variability="discrete" initial="calculated"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="34"/>
    <Output valueReference="35"/>
    <Output valueReference="36"/>
    <Output valueReference="37"/>
    <Output valueReference="38"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="35"/>
    <InitialUnknown valueReference="36"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="38"/>
  </ModelStructure>
</fmiModelDescription>
