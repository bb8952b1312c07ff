<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ScannerEstimator" instantiationToken="{5cef431d-67fc-5290-ec26-5363016474e5}" description="Case C motion estimator: EKF or UKF of the shared-electrode scanner (Euler parametric-resonance model, lumped AMDM measurement with calibrated delay, guarded covariance) with causal per-period amplitude and phase" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="ScannerEstimator" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="F"/>
    <Unit name="N.m.s/rad"/>
    <Unit name="N.m/rad"/>
    <Unit name="V"/>
    <Unit name="V/F"/>
    <Unit name="V2"/>
    <Unit name="deg"/>
    <Unit name="kg.m2"/>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="rad2"/>
    <Unit name="rad2/s2"/>
    <Unit name="rad2/s4"/>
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
    <Float64 name="v_drive" valueReference="1" description="drive voltage on the shared electrodes (without the carrier), held over each sample" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="y_cap" valueReference="2" description="AMDM circuit output" causality="input" variability="continuous" unit="V" start="0"/>
    <Float64 name="theta_ref" valueReference="3" description="reference angle for scoring (score_reference); never used by the filters" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="Ts" valueReference="4" description="sample period; a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length" causality="parameter" variability="fixed" initial="exact" unit="s" min="1e-10" start="1e-7"/>
    <Float64 name="J" valueReference="5" description="moment of inertia (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="1.15e-14"/>
    <Float64 name="k" valueReference="6" description="torsional stiffness (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="N.m/rad" min="0" start="0.00011"/>
    <Float64 name="b" valueReference="7" description="viscous damping (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="N.m.s/rad" min="0" start="5.95e-12"/>
    <Float64 name="C0" valueReference="8" description="Gaussian capacitance amplitude (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="F" min="0" start="5.71e-12"/>
    <Float64 name="theta0" valueReference="9" description="Gaussian capacitance width (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="rad" min="0" start="0.2"/>
    <Float64 name="Cb" valueReference="10" description="capacitance bias (parasitic, Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="F" min="0" start="9.79e-12"/>
    <Float64 name="a_cir" valueReference="11" description="lumped circuit gain, y = a_cir*C + b_cir (Table 5.2: -0.3574 V/pF)" causality="parameter" variability="fixed" initial="exact" unit="V/F" start="-357400000000"/>
    <Float64 name="b_cir" valueReference="12" description="lumped circuit offset (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="V" start="6.3945"/>
    <Float64 name="Q_theta" valueReference="13" description="process noise: variance of the angular acceleration per sample (Eq. 84; Table 5.2's Q_a)" causality="parameter" variability="fixed" initial="exact" unit="rad2/s4" min="0" start="100000000000"/>
    <Float64 name="R" valueReference="14" description="measurement noise variance (Table 5.2)" causality="parameter" variability="fixed" initial="exact" unit="V2" min="0" start="0.000192"/>
    <Int32 name="filter" valueReference="15" description="1 EKF (Algorithm 1), 2 UKF (Algorithm 2)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="2"/>
    <Int32 name="euler" valueReference="16" description="process discretisation: 1 explicit Euler (Eq. 82), 2 semi-implicit Euler" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="ukf_alpha" valueReference="17" description="sigma-point spread alpha (&gt; 0)" causality="parameter" variability="fixed" initial="exact" unit="1" min="0" start="1"/>
    <Float64 name="ukf_beta" valueReference="18" description="prior-knowledge weight beta (2: Gaussian)" causality="parameter" variability="fixed" initial="exact" unit="1" start="2"/>
    <Float64 name="ukf_kappa" valueReference="19" description="secondary scaling kappa (alpha^2*(2 + kappa) &gt; 0)" causality="parameter" variability="fixed" initial="exact" unit="1" start="0"/>
    <Float64 name="delay" valueReference="20" description="calibrated circuit delay: y_cap at t reflects theta(t - delay)" causality="parameter" variability="fixed" initial="exact" unit="s" min="0" start="0"/>
    <Float64 name="theta_init" valueReference="21" description="a-priori angle at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0.05"/>
    <Float64 name="omega_init" valueReference="22" description="a-priori angular velocity at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="P_theta_init" valueReference="23" description="a-priori variance of the angle at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad2" min="0" start="0.0004"/>
    <Float64 name="P_omega_init" valueReference="24" description="a-priori variance of the angular velocity at the start time" causality="parameter" variability="fixed" initial="exact" unit="rad2/s2" min="0" start="3826086.9565217393"/>
    <Boolean name="score_reference" valueReference="25" description="run the period metrics on theta_ref too (ref_* outputs)" causality="parameter" variability="fixed" initial="exact" start="false"/>
    <Float64 name="theta" valueReference="26" description="estimated angle at t + h (delayed posterior predicted over the delay)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega" valueReference="27" description="estimated angular velocity at t + h" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="P_theta" valueReference="28" description="variance of the angle estimate" causality="output" variability="continuous" initial="calculated" unit="rad2"/>
    <Float64 name="P_omega" valueReference="29" description="variance of the angular-velocity estimate" causality="output" variability="continuous" initial="calculated" unit="rad2/s2"/>
    <Float64 name="amplitude_deg" valueReference="30" description="half peak-to-peak angle of the last complete motion period (0 before the first)" causality="output" variability="continuous" initial="calculated" unit="deg"/>
    <Float64 name="phase_deg" valueReference="31" description="phase from the prior drive peak to the angle peak of the last complete period, 360 deg per motion period (SPEC 6.4; -1 without a drive peak, 0 before the first period)" causality="output" variability="continuous" initial="calculated" unit="deg"/>
    <Int32 name="period_count" valueReference="32" description="motion periods of the estimate completed so far" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="period_t_peak" valueReference="33" description="time of the angle peak of the last complete period" causality="output" variability="continuous" initial="calculated" unit="s"/>
    <Float64 name="theta_delayed" valueReference="34" description="filter posterior of the angle at t_delayed" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega_delayed" valueReference="35" description="filter posterior of the angular velocity at t_delayed" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="t_delayed" valueReference="36" description="time of the posterior: t + h - Ts - floor(delay/Ts)*Ts (the start time before the first update)" causality="output" variability="continuous" initial="calculated" unit="s"/>
    <Float64 name="nis" valueReference="37" description="normalised innovation squared of the last update" causality="output" variability="continuous" initial="calculated" unit="1"/>
    <Float64 name="ref_amplitude_deg" valueReference="38" description="amplitude_deg computed on theta_ref (score_reference)" causality="output" variability="continuous" initial="calculated" unit="deg"/>
    <Float64 name="ref_phase_deg" valueReference="39" description="phase_deg computed on theta_ref (score_reference)" causality="output" variability="continuous" initial="calculated" unit="deg"/>
    <Int32 name="ref_period_count" valueReference="40" description="motion periods of theta_ref completed so far" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="ref_period_t_peak" valueReference="41" description="time of the angle peak of the last complete period of theta_ref" causality="output" variability="continuous" initial="calculated" unit="s"/>
    <Int32 name="cholesky_repairs" valueReference="42" description="UKF samples whose covariance needed symmetrising and jitter" causality="output" variability="discrete" initial="calculated"/>
    <Int32 name="joseph_repairs" valueReference="43" description="UKF samples whose posterior was recomputed in Joseph form" causality="output" variability="discrete" initial="calculated"/>
    <Int32 name="ekf_fallbacks" valueReference="44" description="UKF samples done by the EKF step" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="x" valueReference="45" description="the estimate (theta [rad], omega [rad/s]) at t + h: the outputs theta, omega as one array" causality="output" variability="continuous" initial="calculated">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="P" valueReference="46" description="covariance of (theta, omega) at t + h, row-major: P_theta [rad2], the angle-rate covariance [rad2/s] twice, P_omega [rad2/s2]" causality="output" variability="continuous" initial="calculated">
      <Dimension start="2"/>
      <Dimension start="2"/>
    </Float64>
  </ModelVariables>
  <ModelStructure>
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
    <Output valueReference="46"/>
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
    <InitialUnknown valueReference="46"/>
  </ModelStructure>
</fmiModelDescription>
