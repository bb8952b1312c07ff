<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CombSensor" guid="{01160512-f656-c9e0-38e7-3b25abbb225a}" description="Case B sensing circuit: comb-finger capacitance with a maximum at the threshold angle (Gaussian or logistic-gain profile), DC transimpedance readout, feedthrough and seeded noise" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="CombSensor" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi2Warning)"/>
    <Category name="logStatusError" description="Errors (fmi2Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi2Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="2e-6"/>
  <ModelVariables>
    <ScalarVariable name="theta" valueReference="0" description="mirror tilt angle" causality="input" variability="continuous">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="1" description="mirror angular velocity" causality="input" variability="continuous">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="v_drive" valueReference="2" description="comb drive voltage (informational; the feedthrough uses dv_drive)" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="dv_drive" valueReference="3" description="rate of the drive voltage, source of the feedthrough k_ft*dv_drive" causality="input" variability="continuous">
      <Real start="0" unit="V/s"/>
    </ScalarVariable>
    <ScalarVariable name="profile" valueReference="0" description="capacitance profile: 1 Gaussian, 2 logistic gain (Eq. 74-75)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="C0" valueReference="4" description="peak capacitance above Cb (Gaussian amplitude; logistic: C(theta_th) = C0 + Cb)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta0" valueReference="5" description="Gaussian width" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.05" unit="rad" min="1e-9"/>
    </ScalarVariable>
    <ScalarVariable name="Cb" valueReference="6" description="capacitance bias" causality="parameter" variability="fixed" initial="exact">
      <Real start="5e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta_th" valueReference="7" description="threshold angle: maximum of C_s (0.0037 rad identified, section 4.4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0037" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="N_g" valueReference="8" description="logistic gain normalisation (gain saturates at +-N_g/2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0034" unit="V.s/rad"/>
    </ScalarVariable>
    <ScalarVariable name="N_theta" valueReference="9" description="logistic angle normalisation (slope at theta_th: N_g*N_theta/4)" causality="parameter" variability="fixed" initial="exact">
      <Real start="200" unit="1/rad"/>
    </ScalarVariable>
    <ScalarVariable name="R_s" valueReference="10" description="transimpedance feedback resistance (Table 4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10000000" unit="Ohm" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="V_bias" valueReference="11" description="sensing bias (Table 4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="k_ft" valueReference="12" description="drive feedthrough gain: y_ft = k_ft*dv_drive" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="noise_sigma" valueReference="13" description="standard deviation of the white output noise (Table 4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0435" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="noise_corner" valueReference="14" description="1/f corner of the output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="adc_bits" valueReference="1" description="DAQ resolution: y_cap is quantised to LSB = 2*adc_range/2^adc_bits (0: no converter; default 16, the NI PCIe-6251 of section 4.4.1)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="16" min="0" max="32"/>
    </ScalarVariable>
    <ScalarVariable name="adc_range" valueReference="15" description="DAQ full scale +-adc_range (default 2 V: the PCIe-6251's smallest range holding case B's y_cap, about +-1.1 V with noise)" causality="parameter" variability="fixed" initial="exact">
      <Real start="2" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="2" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="device_seed" valueReference="3" description="fabricated device: 0 the parameters as given; any other value draws the comb's amplitude, width, threshold angle, base, asymmetry and feedthrough from the sense_* tolerances of mjcf/scanner_ch4/README.md (the same comb as MicroScannerPlant's of that seed)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="y_cap" valueReference="16" description="sensing voltage" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="C_s" valueReference="17" description="sensing capacitance" causality="output" variability="continuous" initial="calculated">
      <Real unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="adc_clipped" valueReference="4" description="samples the converter clipped so far (the first is logged as a warning)" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
