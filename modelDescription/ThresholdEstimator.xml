<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ThresholdEstimator" guid="{35534560-a53c-14f7-27bf-0b8fec0751a6}" description="Case B motion estimator: causal derivative-of-Gaussian threshold-crossing detector and hybrid EKF (Table 4.1) with late crossings fused at their instant" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ThresholdEstimator" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="1/rad"/>
    <Unit name="F"/>
    <Unit name="Ohm"/>
    <Unit name="V"/>
    <Unit name="V.s/rad"/>
    <Unit name="V2"/>
    <Unit name="kg.m2"/>
    <Unit name="rad"/>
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
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="2e-6"/>
  <ModelVariables>
    <ScalarVariable name="v_drive" valueReference="0" description="drive voltage, held over each sample" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_cap" valueReference="1" description="comb sensing voltage (transimpedance output)" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="Ts" valueReference="2" description="sample period (500 kHz, Table 4.2); a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length" causality="parameter" variability="fixed" initial="exact">
      <Real start="2e-6" unit="s" min="1e-10"/>
    </ScalarVariable>
    <ScalarVariable name="omega_n" valueReference="3" description="natural frequency of the tilt mode (identified from the ring-down, section 4.4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="3924.4775428643698" unit="rad/s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="zeta" valueReference="4" description="damping ratio of the tilt mode (section 4.4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0066" unit="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="J" valueReference="5" description="moment of inertia (drive torque / J; SPEC 5.1 feasible point)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-12" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="Cdr0" valueReference="6" description="peak of the Gaussian drive capacitance Cdr0*exp(-(theta/theta0_dr)^2) (Eq. 67)" causality="parameter" variability="fixed" initial="exact">
      <Real start="3e-11" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta0_dr" valueReference="7" description="angular width of the drive capacitance" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.2" unit="rad" min="1e-9"/>
    </ScalarVariable>
    <ScalarVariable name="profile" valueReference="0" description="sensing capacitance profile: 1 Gaussian, 2 logistic gain (Eq. 74-75), as CombSensor" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="C0" valueReference="8" description="peak sensing capacitance above Cb (Gaussian amplitude; logistic: C(theta_th) = C0 + Cb)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta0" valueReference="9" description="Gaussian width of the sensing capacitance" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.05" unit="rad" min="1e-9"/>
    </ScalarVariable>
    <ScalarVariable name="Cb" valueReference="10" description="sensing capacitance bias" causality="parameter" variability="fixed" initial="exact">
      <Real start="5e-12" unit="F"/>
    </ScalarVariable>
    <ScalarVariable name="theta_th" valueReference="11" description="threshold angle: maximum of the sensing capacitance (section 4.4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0037" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="N_g" valueReference="12" description="logistic gain normalisation (profile = 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0034" unit="V.s/rad"/>
    </ScalarVariable>
    <ScalarVariable name="N_theta" valueReference="13" description="logistic angle normalisation (profile = 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="200" unit="1/rad"/>
    </ScalarVariable>
    <ScalarVariable name="R_s" valueReference="14" description="transimpedance feedback resistance (Table 4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10000000" unit="Ohm" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="V_bias" valueReference="15" description="sensing bias voltage (Table 4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="10" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="R_cap" valueReference="16" description="variance of the y_cap noise (Table 4.2: sigma_n = 0.0435 V)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0018922499999999998" unit="V2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="R_theta_th" valueReference="17" description="variance of the angle at a detected crossing (from detection-error statistics)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-6" unit="rad2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="Q_theta" valueReference="18" description="process noise variance of the angle per sample" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="Q_omega" valueReference="19" description="process noise variance of the angular velocity per sample" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.001" unit="rad2/s2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="dog_width" valueReference="1" description="DOG filter width w [samples] (Table 4.2); detections are known w/2 samples late" causality="parameter" variability="fixed" initial="exact">
      <Integer start="400" min="4" max="8192"/>
    </ScalarVariable>
    <ScalarVariable name="dog_sigma" valueReference="20" description="standard deviation of the DOG filter [samples] (Table 4.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="15" unit="1" min="0.5"/>
    </ScalarVariable>
    <ScalarVariable name="dog_min_response" valueReference="21" description="detection floor on the DOG response [V per sample]: local maxima at or below it are not crossings" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0014" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="dog_look_behind" valueReference="2" description="non-maximum suppression look-behind and refractory time [samples]; 0: dog_width/2" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0" max="8192"/>
    </ScalarVariable>
    <ScalarVariable name="hybrid" valueReference="0" description="fuse the detected threshold crossings (false: the plain EKF on the same data)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="discretisation" valueReference="3" description="process discretisation: 1 forward Euler (Eq. 70), 2 exact exponential of the linear part" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="crossing_fusion" valueReference="4" description="angle row of a crossing: 1 at its sample (Table 4.1), 2 with the sub-sample fraction (H = [1, frac*Ts])" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="crossing_model" valueReference="5" description="angle a crossing measures: 1 theta_th (Table 4.1), 2 the angle of steepest rise of the noise-free y_cap at the a-priori amplitude" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="jacobian" valueReference="6" description="linearisation of the y_cap row: 1 pseudo-linear H = [0, h_cap(theta)] (Table 4.1), 2 the full Jacobian of h_cap(theta)*omega, H = [h_cap'(theta)*omega, h_cap(theta)]" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="theta_init" valueReference="22" description="a-priori angle at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_init" valueReference="23" description="a-priori angular velocity at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_theta_init" valueReference="24" description="a-priori variance of the angle at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-6" unit="rad2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="P_omega_init" valueReference="25" description="a-priori variance of the angular velocity at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="rad2/s2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="theta" valueReference="26" description="estimated tilt angle at t + h (a priori: all measurements up to t + h - Ts)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="27" description="estimated angular velocity at t + h" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_theta" valueReference="28" description="variance of the angle estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad2"/>
    </ScalarVariable>
    <ScalarVariable name="P_omega" valueReference="29" description="variance of the angular-velocity estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad2/s2"/>
    </ScalarVariable>
    <ScalarVariable name="threshold_event" valueReference="1" description="the detector reported a crossing in the last step (fused if hybrid)" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="threshold_count" valueReference="7" description="crossings reported by the detector so far" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="threshold_time" valueReference="30" description="sub-sample instant of the last reported crossing (-1 before the first)" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="threshold_angle" valueReference="31" description="angle the last crossing was fused as (theta_th or the peak-slope angle)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="dog_response" valueReference="32" description="latest DOG response [V per sample] (0 until the kernel has filled)" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
