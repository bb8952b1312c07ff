<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="CombSensor" instantiationToken="{83780377-537b-7f2f-372f-7778e8e6388c}" description="Case B sensing circuit: comb-finger capacitance with a maximum at the threshold angle (Gaussian or logistic-gain profile), DC transimpedance readout, feedthrough and seeded noise" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="CombSensor" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="1/rad"/>
    <Unit name="F"/>
    <Unit name="Hz"/>
    <Unit name="Ohm"/>
    <Unit name="V"/>
    <Unit name="V.s/rad"/>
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
    <Float64 name="theta" valueReference="1" description="mirror tilt angle" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="omega" valueReference="2" description="mirror angular velocity" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="v_drive" valueReference="3" description="comb drive voltage (informational; the feedthrough uses dv_drive)" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="dv_drive" valueReference="4" description="rate of the drive voltage, source of the feedthrough k_ft*dv_drive" causality="input" variability="continuous" unit="V/s" start="0"/>
    <Int32 name="profile" valueReference="5" description="capacitance profile: 1 Gaussian, 2 logistic gain (Eq. 74-75)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="C0" valueReference="6" description="peak capacitance above Cb (Gaussian amplitude; logistic: C(theta_th) = C0 + Cb)" causality="parameter" variability="fixed" initial="exact" unit="F" start="1e-12"/>
    <Float64 name="theta0" valueReference="7" description="Gaussian width" causality="parameter" variability="fixed" initial="exact" unit="rad" min="1e-9" start="0.05"/>
    <Float64 name="Cb" valueReference="8" description="capacitance bias" causality="parameter" variability="fixed" initial="exact" unit="F" start="5e-12"/>
    <Float64 name="theta_th" valueReference="9" description="threshold angle: maximum of C_s (0.0037 rad identified, section 4.4.2)" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0.0037"/>
    <Float64 name="N_g" valueReference="10" description="logistic gain normalisation (gain saturates at +-N_g/2)" causality="parameter" variability="fixed" initial="exact" unit="V.s/rad" start="0.0034"/>
    <Float64 name="N_theta" valueReference="11" description="logistic angle normalisation (slope at theta_th: N_g*N_theta/4)" causality="parameter" variability="fixed" initial="exact" unit="1/rad" start="200"/>
    <Float64 name="R_s" valueReference="12" description="transimpedance feedback resistance (Table 4.2)" causality="parameter" variability="fixed" initial="exact" unit="Ohm" min="0" start="10000000"/>
    <Float64 name="V_bias" valueReference="13" description="sensing bias (Table 4.2)" causality="parameter" variability="fixed" initial="exact" unit="V" start="10"/>
    <Float64 name="k_ft" valueReference="14" description="drive feedthrough gain: y_ft = k_ft*dv_drive" causality="parameter" variability="fixed" initial="exact" unit="s" start="0"/>
    <Float64 name="noise_sigma" valueReference="15" description="standard deviation of the white output noise (Table 4.2)" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="0.0435"/>
    <Float64 name="noise_corner" valueReference="16" description="1/f corner of the output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="10"/>
    <Int32 name="adc_bits" valueReference="17" description="DAQ resolution: y_cap is quantised to LSB = 2*adc_range/2^adc_bits (0: no converter; default 16, the NI PCIe-6251 of section 4.4.1)" causality="parameter" variability="fixed" initial="exact" min="0" max="32" start="16"/>
    <Float64 name="adc_range" valueReference="18" description="DAQ full scale +-adc_range (default 2 V: the PCIe-6251's smallest range holding case B's y_cap, about +-1.1 V with noise)" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="2"/>
    <Int32 name="seed" valueReference="19" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact" min="0" start="1"/>
    <Int32 name="device_seed" valueReference="20" description="fabricated device: 0 the parameters as given; any other value draws the comb's amplitude, width, threshold angle, base, asymmetry and feedthrough from the sense_* tolerances of mjcf/scanner_ch4/README.md (the same comb as MicroScannerPlant's of that seed)" causality="parameter" variability="fixed" initial="exact" min="0" start="0"/>
    <Float64 name="y_cap" valueReference="21" description="sensing voltage" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="C_s" valueReference="22" description="sensing capacitance" causality="output" variability="continuous" initial="calculated" unit="F"/>
    <Int32 name="adc_clipped" valueReference="23" description="samples the converter clipped so far (the first is logged as a warning)" causality="output" variability="discrete" initial="calculated"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="21"/>
    <Output valueReference="22"/>
    <Output valueReference="23"/>
    <InitialUnknown valueReference="21"/>
    <InitialUnknown valueReference="22"/>
    <InitialUnknown valueReference="23"/>
  </ModelStructure>
</fmiModelDescription>
