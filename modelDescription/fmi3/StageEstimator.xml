<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="StageEstimator" instantiationToken="{5fd5d7d8-95be-16d3-7ab3-b784406d95d7}" description="Case A motion estimator: EKF of the micro-stage tilt (exact ZOH linear 2nd-order model, state-dependent capacitive measurement gain, 1 to 4 channels, pseudo-linear or full Jacobian, information or Joseph form)" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="StageEstimator" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi3Warning)"/>
    <Category name="logStatusError" description="Errors (fmi3Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi3Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="1.6e-6"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="u_drive" valueReference="1" description="drive voltage, held over each sample (zero-order hold)" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="y_1A" valueReference="2" description="sensing voltage of channel 1A" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="y_1B" valueReference="3" description="sensing voltage of channel 1B" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="y_2A" valueReference="4" description="sensing voltage of channel 2A" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="y_2B" valueReference="5" description="sensing voltage of channel 2B" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="Ts" valueReference="6" description="sample period; a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length" causality="parameter" variability="fixed" initial="exact" unit="s" min="1e-10" start="1.6e-6"/>
    <Float64 name="omega_n" valueReference="7" description="natural frequency of the tilt mode (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="0" start="10772.5212091594"/>
    <Float64 name="zeta" valueReference="8" description="damping ratio of the tilt mode (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="1" min="0" start="0.005"/>
    <Float64 name="b_c" valueReference="9" description="input gain of the tilt mode (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="rad/(s2.V)" start="3782.5"/>
    <Boolean name="use_1A" valueReference="10" description="fuse channel 1A in the measurement update" causality="parameter" variability="fixed" initial="exact" start="true"/>
    <Float64 name="D_n_1A" valueReference="11" description="neutral gap of channel 1A (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="1.92e-5"/>
    <Float64 name="eta_1A" valueReference="12" description="effective readout gain of channel 1A (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="V.s/F" start="-24075200"/>
    <Boolean name="use_1B" valueReference="13" description="fuse channel 1B in the measurement update" causality="parameter" variability="fixed" initial="exact" start="true"/>
    <Float64 name="D_n_1B" valueReference="14" description="neutral gap of channel 1B (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="1.92e-5"/>
    <Float64 name="eta_1B" valueReference="15" description="effective readout gain of channel 1B (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="V.s/F" start="-24075200"/>
    <Boolean name="use_2A" valueReference="16" description="fuse channel 2A in the measurement update" causality="parameter" variability="fixed" initial="exact" start="true"/>
    <Float64 name="D_n_2A" valueReference="17" description="neutral gap of channel 2A (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="1.92e-5"/>
    <Float64 name="eta_2A" valueReference="18" description="effective readout gain of channel 2A (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="V.s/F" start="-24075200"/>
    <Boolean name="use_2B" valueReference="19" description="fuse channel 2B in the measurement update" causality="parameter" variability="fixed" initial="exact" start="true"/>
    <Float64 name="D_n_2B" valueReference="20" description="neutral gap of channel 2B (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="1.92e-5"/>
    <Float64 name="eta_2B" valueReference="21" description="effective readout gain of channel 2B (Table 3.3)" causality="parameter" variability="fixed" initial="exact" unit="V.s/F" start="-24075200"/>
    <Float64 name="W" valueReference="22" description="total width across the rotors (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.00278"/>
    <Float64 name="S_A" valueReference="23" description="width of the outer (large) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.0004"/>
    <Float64 name="S_B" valueReference="24" description="width of the inner (small) stator electrodes (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.00032"/>
    <Float64 name="D_W" valueReference="25" description="distance between inner and outer stator (Table A.2)" causality="parameter" variability="fixed" initial="exact" unit="m" min="0" start="0.000195"/>
    <Float64 name="eps_r" valueReference="26" description="relative permittivity of the gap" causality="parameter" variability="fixed" initial="exact" unit="1" min="0" start="1"/>
    <Float64 name="Q" valueReference="27" description="process noise variance on the drive input per sample (Eq. 49: Qd = Gamma*Q*Gamma')" causality="parameter" variability="fixed" initial="exact" unit="V2" min="0" start="0.01"/>
    <Float64 name="R" valueReference="28" description="measurement noise variance of each channel" causality="parameter" variability="fixed" initial="exact" unit="V2" min="0" start="1e-8"/>
    <Int32 name="jacobian" valueReference="29" description="measurement Jacobian: 1 pseudo-linear H = [0, h(theta)] (Eq. 50), 2 full" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Int32 name="update_form" valueReference="30" description="measurement update: 1 sequential scalar Joseph updates, 2 the joint update in information form (default; the same estimate to rounding, faster with several channels)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="2"/>
    <Float64 name="theta_init" valueReference="31" description="a-priori angle at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="omega_init" valueReference="32" description="a-priori angular velocity at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="P_theta_init" valueReference="33" description="a-priori variance of the angle at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad2" min="0" start="9e-6"/>
    <Float64 name="P_omega_init" valueReference="34" description="a-priori variance of the angular velocity at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad2/s2" min="0" start="900"/>
    <Float64 name="theta" valueReference="35" description="estimated tilt angle at t + h (a priori: all measurements up to t + h - Ts)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega" valueReference="36" description="estimated angular velocity at t + h" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="P_theta" valueReference="37" description="variance of the angle estimate" causality="output" variability="continuous" initial="calculated" unit="rad2"/>
    <Float64 name="P_omega" valueReference="38" description="variance of the angular-velocity estimate" causality="output" variability="continuous" initial="calculated" unit="rad2/s2"/>
    <Float64 name="nis" valueReference="39" description="normalised innovation squared of the last update, summed over the fused channels" causality="output" variability="continuous" initial="calculated" unit="1"/>
    <Float64 name="x" valueReference="40" description="the estimate (theta [rad], omega [rad/s]) at t + h: the outputs theta, omega as one array" causality="output" variability="continuous" initial="calculated">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="P" valueReference="41" description="covariance of (theta, omega) at t + h, row-major: P_theta [rad2], the angle-rate covariance [rad2/s] twice, P_omega [rad2/s2]" causality="output" variability="continuous" initial="calculated">
      <Dimension start="2"/>
      <Dimension start="2"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="35"/>
    <Output valueReference="36"/>
    <Output valueReference="37"/>
    <Output valueReference="38"/>
    <Output valueReference="39"/>
    <Output valueReference="40"/>
    <Output valueReference="41"/>
    <InitialUnknown valueReference="35"/>
    <InitialUnknown valueReference="36"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="38"/>
    <InitialUnknown valueReference="39"/>
    <InitialUnknown valueReference="40"/>
    <InitialUnknown valueReference="41"/>
  </ModelStructure>
</fmiModelDescription>
