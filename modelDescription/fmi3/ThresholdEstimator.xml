<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ThresholdEstimator" instantiationToken="{f88eae94-20c3-3944-41ac-367ebc2efd16}" description="Case B motion estimator: causal derivative-of-Gaussian threshold-crossing detector and hybrid EKF (Table 4.1) with late crossings fused at their instant" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="ThresholdEstimator" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi3Warning)"/>
    <Category name="logStatusError" description="Errors (fmi3Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi3Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.01" stepSize="2e-6"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="v_drive" valueReference="1" description="drive voltage, held over each sample" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="y_cap" valueReference="2" description="comb sensing voltage (transimpedance output)" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="Ts" valueReference="3" description="sample period (500 kHz, Table 4.2); a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length" causality="parameter" variability="fixed" initial="exact" unit="s" min="1e-10" start="2e-6"/>
    <Float64 name="omega_n" valueReference="4" description="natural frequency of the tilt mode (identified from the ring-down, section 4.4.2)" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="0" start="3924.4775428643698"/>
    <Float64 name="zeta" valueReference="5" description="damping ratio of the tilt mode (section 4.4.2)" causality="parameter" variability="fixed" initial="exact" unit="1" min="0" start="0.0066"/>
    <Float64 name="J" valueReference="6" description="moment of inertia (drive torque / J; SPEC 5.1 feasible point)" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="1e-12"/>
    <Float64 name="Cdr0" valueReference="7" description="peak of the Gaussian drive capacitance Cdr0*exp(-(theta/theta0_dr)^2) (Eq. 67)" causality="parameter" variability="fixed" initial="exact" unit="F" start="3e-11"/>
    <Float64 name="theta0_dr" valueReference="8" description="angular width of the drive capacitance" causality="parameter" variability="fixed" initial="exact" unit="rad" min="1e-9" start="0.2"/>
    <Int32 name="profile" valueReference="9" description="sensing capacitance profile: 1 Gaussian, 2 logistic gain (Eq. 74-75), as CombSensor" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="C0" valueReference="10" description="peak sensing capacitance above Cb (Gaussian amplitude; logistic: C(theta_th) = C0 + Cb)" causality="parameter" variability="fixed" initial="exact" unit="F" start="1e-12"/>
    <Float64 name="theta0" valueReference="11" description="Gaussian width of the sensing capacitance" causality="parameter" variability="fixed" initial="exact" unit="rad" min="1e-9" start="0.05"/>
    <Float64 name="Cb" valueReference="12" description="sensing capacitance bias" causality="parameter" variability="fixed" initial="exact" unit="F" start="5e-12"/>
    <Float64 name="theta_th" valueReference="13" description="threshold angle: maximum of the sensing capacitance (section 4.4.2)" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0.0037"/>
    <Float64 name="N_g" valueReference="14" description="logistic gain normalisation (profile = 2)" causality="parameter" variability="fixed" initial="exact" unit="V.s/rad" start="0.0034"/>
    <Float64 name="N_theta" valueReference="15" description="logistic angle normalisation (profile = 2)" causality="parameter" variability="fixed" initial="exact" unit="1/rad" start="200"/>
    <Float64 name="R_s" valueReference="16" description="transimpedance feedback resistance (Table 4.2)" causality="parameter" variability="fixed" initial="exact" unit="Ohm" min="0" start="10000000"/>
    <Float64 name="V_bias" valueReference="17" description="sensing bias voltage (Table 4.2)" causality="parameter" variability="fixed" initial="exact" unit="V" start="10"/>
    <Float64 name="R_cap" valueReference="18" description="variance of the y_cap noise (Table 4.2: sigma_n = 0.0435 V)" causality="parameter" variability="fixed" initial="exact" unit="V2" min="0" start="0.0018922499999999998"/>
    <Float64 name="R_theta_th" valueReference="19" description="variance of the angle at a detected crossing (from detection-error statistics)" causality="parameter" variability="fixed" initial="exact" unit="rad2" min="0" start="1e-6"/>
    <Float64 name="Q_theta" valueReference="20" description="process noise variance of the angle per sample" causality="parameter" variability="fixed" initial="exact" unit="rad2" min="0" start="0"/>
    <Float64 name="Q_omega" valueReference="21" description="process noise variance of the angular velocity per sample" causality="parameter" variability="fixed" initial="exact" unit="rad2/s2" min="0" start="0.001"/>
    <Int32 name="dog_width" valueReference="22" description="DOG filter width w [samples] (Table 4.2); detections are known w/2 samples late" causality="parameter" variability="fixed" initial="exact" min="4" max="8192" start="400"/>
    <Float64 name="dog_sigma" valueReference="23" description="standard deviation of the DOG filter [samples] (Table 4.2)" causality="parameter" variability="fixed" initial="exact" unit="1" min="0.5" start="15"/>
    <Float64 name="dog_min_response" valueReference="24" description="detection floor on the DOG response [V per sample]: local maxima at or below it are not crossings" causality="parameter" variability="fixed" initial="exact" unit="V" start="0.0014"/>
    <Int32 name="dog_look_behind" valueReference="25" description="non-maximum suppression look-behind and refractory time [samples]; 0: dog_width/2" causality="parameter" variability="fixed" initial="exact" min="0" max="8192" start="0"/>
    <Boolean name="hybrid" valueReference="26" description="fuse the detected threshold crossings (false: the plain EKF on the same data)" causality="parameter" variability="fixed" initial="exact" start="true"/>
    <Int32 name="discretisation" valueReference="27" description="process discretisation: 1 forward Euler (Eq. 70), 2 exact exponential of the linear part" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Int32 name="crossing_fusion" valueReference="28" description="angle row of a crossing: 1 at its sample (Table 4.1), 2 with the sub-sample fraction (H = [1, frac*Ts])" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Int32 name="crossing_model" valueReference="29" description="angle a crossing measures: 1 theta_th (Table 4.1), 2 the angle of steepest rise of the noise-free y_cap at the a-priori amplitude" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Int32 name="jacobian" valueReference="30" description="linearisation of the y_cap row: 1 pseudo-linear H = [0, h_cap(theta)] (Table 4.1), 2 the full Jacobian of h_cap(theta)*omega, H = [h_cap'(theta)*omega, h_cap(theta)]" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="theta_init" valueReference="31" description="a-priori angle at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="omega_init" valueReference="32" description="a-priori angular velocity at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="P_theta_init" valueReference="33" description="a-priori variance of the angle at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad2" min="0" start="1e-6"/>
    <Float64 name="P_omega_init" valueReference="34" description="a-priori variance of the angular velocity at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad2/s2" min="0" start="1"/>
    <Float64 name="theta" valueReference="35" description="estimated tilt angle at t + h (a priori: all measurements up to t + h - Ts)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega" valueReference="36" description="estimated angular velocity at t + h" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="P_theta" valueReference="37" description="variance of the angle estimate" causality="output" variability="continuous" initial="calculated" unit="rad2"/>
    <Float64 name="P_omega" valueReference="38" description="variance of the angular-velocity estimate" causality="output" variability="continuous" initial="calculated" unit="rad2/s2"/>
    <Boolean name="threshold_event" valueReference="39" description="the detector reported a crossing in the last step (fused if hybrid)" causality="output" variability="discrete" initial="calculated"/>
    <Int32 name="threshold_count" valueReference="40" description="crossings reported by the detector so far" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="threshold_time" valueReference="41" description="sub-sample instant of the last reported crossing (-1 before the first)" causality="output" variability="continuous" initial="calculated" unit="s"/>
    <Float64 name="threshold_angle" valueReference="42" description="angle the last crossing was fused as (theta_th or the peak-slope angle)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="dog_response" valueReference="43" description="latest DOG response [V per sample] (0 until the kernel has filled)" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="x" valueReference="44" description="the estimate (theta [rad], omega [rad/s]) at t + h: the outputs theta, omega as one array" causality="output" variability="continuous" initial="calculated">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="P" valueReference="45" description="covariance of (theta, omega) at t + h, row-major: P_theta [rad2], the angle-rate covariance [rad2/s] twice, P_omega [rad2/s2]" causality="output" variability="continuous" initial="calculated">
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
    <Output valueReference="42"/>
    <Output valueReference="43"/>
    <Output valueReference="44"/>
    <Output valueReference="45"/>
    <InitialUnknown valueReference="35"/>
    <InitialUnknown valueReference="36"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="38"/>
    <InitialUnknown valueReference="39"/>
    <InitialUnknown valueReference="40"/>
    <InitialUnknown valueReference="41"/>
    <InitialUnknown valueReference="42"/>
    <InitialUnknown valueReference="43"/>
    <InitialUnknown valueReference="44"/>
    <InitialUnknown valueReference="45"/>
  </ModelStructure>
</fmiModelDescription>
