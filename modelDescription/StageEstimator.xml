<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="StageEstimator" guid="{92996be0-7d8d-eb63-51a1-e73e3eee106f}" description="Case A motion estimator: EKF of the micro-stage tilt (exact ZOH linear 2nd-order model, state-dependent capacitive measurement gain, 1 to 4 channels, pseudo-linear or full Jacobian, information or Joseph form)" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="StageEstimator" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="V"/>
    <Unit name="V.s/F"/>
    <Unit name="V2"/>
    <Unit name="m"/>
    <Unit name="rad"/>
    <Unit name="rad/(s2.V)"/>
    <Unit name="rad/s"/>
    <Unit name="rad2"/>
    <Unit name="rad2/s2"/>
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
    <ScalarVariable name="u_drive" valueReference="0" description="drive voltage, held over each sample (zero-order hold)" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_1A" valueReference="1" description="sensing voltage of channel 1A" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_1B" valueReference="2" description="sensing voltage of channel 1B" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_2A" valueReference="3" description="sensing voltage of channel 2A" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_2B" valueReference="4" description="sensing voltage of channel 2B" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="Ts" valueReference="5" description="sample period; a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.6e-6" unit="s" min="1e-10"/>
    </ScalarVariable>
    <ScalarVariable name="omega_n" valueReference="6" description="natural frequency of the tilt mode (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10772.5212091594" unit="rad/s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="zeta" valueReference="7" description="damping ratio of the tilt mode (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.005" unit="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="b_c" valueReference="8" description="input gain of the tilt mode (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="3782.5" unit="rad/(s2.V)"/>
    </ScalarVariable>
    <ScalarVariable name="use_1A" valueReference="0" description="fuse channel 1A in the measurement update" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="D_n_1A" valueReference="9" description="neutral gap of channel 1A (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.92e-5" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="eta_1A" valueReference="10" description="effective readout gain of channel 1A (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-24075200" unit="V.s/F"/>
    </ScalarVariable>
    <ScalarVariable name="use_1B" valueReference="1" description="fuse channel 1B in the measurement update" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="D_n_1B" valueReference="11" description="neutral gap of channel 1B (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.92e-5" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="eta_1B" valueReference="12" description="effective readout gain of channel 1B (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-24075200" unit="V.s/F"/>
    </ScalarVariable>
    <ScalarVariable name="use_2A" valueReference="2" description="fuse channel 2A in the measurement update" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="D_n_2A" valueReference="13" description="neutral gap of channel 2A (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.92e-5" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="eta_2A" valueReference="14" description="effective readout gain of channel 2A (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-24075200" unit="V.s/F"/>
    </ScalarVariable>
    <ScalarVariable name="use_2B" valueReference="3" description="fuse channel 2B in the measurement update" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="D_n_2B" valueReference="15" description="neutral gap of channel 2B (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.92e-5" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="eta_2B" valueReference="16" description="effective readout gain of channel 2B (Table 3.3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-24075200" unit="V.s/F"/>
    </ScalarVariable>
    <ScalarVariable name="W" valueReference="17" description="total width across the rotors (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00278" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="S_A" valueReference="18" description="width of the outer (large) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0004" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="S_B" valueReference="19" description="width of the inner (small) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00032" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="D_W" valueReference="20" description="distance between inner and outer stator (Table A.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.000195" unit="m" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="eps_r" valueReference="21" description="relative permittivity of the gap" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="Q" valueReference="22" description="process noise variance on the drive input per sample (Eq. 49: Qd = Gamma*Q*Gamma')" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.01" unit="V2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="R" valueReference="23" description="measurement noise variance of each channel" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-8" unit="V2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="jacobian" valueReference="0" description="measurement Jacobian: 1 pseudo-linear H = [0, h(theta)] (Eq. 50), 2 full" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="update_form" valueReference="1" description="measurement update: 1 sequential scalar Joseph updates, 2 the joint update in information form (default; the same estimate to rounding, faster with several channels)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="2" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="theta_init" valueReference="24" description="a-priori angle at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_init" valueReference="25" description="a-priori angular velocity at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_theta_init" valueReference="26" description="a-priori variance of the angle at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="9e-6" unit="rad2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="P_omega_init" valueReference="27" description="a-priori variance of the angular velocity at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="900" unit="rad2/s2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="theta" valueReference="28" description="estimated tilt angle at t + h (a priori: all measurements up to t + h - Ts)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="29" description="estimated angular velocity at t + h" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_theta" valueReference="30" description="variance of the angle estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad2"/>
    </ScalarVariable>
    <ScalarVariable name="P_omega" valueReference="31" description="variance of the angular-velocity estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad2/s2"/>
    </ScalarVariable>
    <ScalarVariable name="nis" valueReference="32" description="normalised innovation squared of the last update, summed over the fused channels" causality="output" variability="continuous" initial="calculated">
      <Real unit="1"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
