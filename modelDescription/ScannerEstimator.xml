<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ScannerEstimator" guid="{d460c9ea-1045-54dd-3110-78ade3f5ee1c}" description="Case C motion estimator: EKF or UKF of the shared-electrode scanner (Euler parametric-resonance model, lumped AMDM measurement with calibrated delay, guarded covariance) with causal per-period amplitude and phase" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ScannerEstimator" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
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
    <Category name="logStatusWarning" description="Warnings (fmi2Warning)"/>
    <Category name="logStatusError" description="Errors (fmi2Error): wrong call sequence, invalid arguments, refused values"/>
    <Category name="logStatusFatal" description="Fatal errors (fmi2Fatal): internal failures; the instance can only be freed"/>
    <Category name="logAll" description="Everything, including a trace of the calls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.001" stepSize="1e-7"/>
  <ModelVariables>
    <ScalarVariable name="v_drive" valueReference="0" description="drive voltage on the shared electrodes (without the carrier), held over each sample" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="y_cap" valueReference="1" description="AMDM circuit output" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="theta_ref" valueReference="2" description="reference angle for scoring (score_reference); never used by the filters" causality="input" variability="continuous">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="Ts" valueReference="3" description="sample period; a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e-7" unit="s" min="1e-10"/>
    </ScalarVariable>
    <ScalarVariable name="J" valueReference="4" description="moment of inertia (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.15e-14" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="5" description="torsional stiffness (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00011" unit="N.m/rad" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="b" valueReference="6" description="viscous damping (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="5.95e-12" unit="N.m.s/rad" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="C0" valueReference="7" description="Gaussian capacitance amplitude (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="5.71e-12" unit="F" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="theta0" valueReference="8" description="Gaussian capacitance width (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.2" unit="rad" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="Cb" valueReference="9" description="capacitance bias (parasitic, Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="9.79e-12" unit="F" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="a_cir" valueReference="10" description="lumped circuit gain, y = a_cir*C + b_cir (Table 5.2: -0.3574 V/pF)" causality="parameter" variability="fixed" initial="exact">
      <Real start="-357400000000" unit="V/F"/>
    </ScalarVariable>
    <ScalarVariable name="b_cir" valueReference="11" description="lumped circuit offset (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.3945" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="Q_theta" valueReference="12" description="process noise: variance of the angular acceleration per sample (Eq. 84; Table 5.2's Q_a)" causality="parameter" variability="fixed" initial="exact">
      <Real start="100000000000" unit="rad2/s4" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="R" valueReference="13" description="measurement noise variance (Table 5.2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.000192" unit="V2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="filter" valueReference="0" description="1 EKF (Algorithm 1), 2 UKF (Algorithm 2)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="2" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="euler" valueReference="1" description="process discretisation: 1 explicit Euler (Eq. 82), 2 semi-implicit Euler" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="ukf_alpha" valueReference="14" description="sigma-point spread alpha (&gt; 0)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="ukf_beta" valueReference="15" description="prior-knowledge weight beta (2: Gaussian)" causality="parameter" variability="fixed" initial="exact">
      <Real start="2" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="ukf_kappa" valueReference="16" description="secondary scaling kappa (alpha^2*(2 + kappa) &gt; 0)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="delay" valueReference="17" description="calibrated circuit delay: y_cap at t reflects theta(t - delay)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="s" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="theta_init" valueReference="18" description="a-priori angle at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.05" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_init" valueReference="19" description="a-priori angular velocity at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_theta_init" valueReference="20" description="a-priori variance of the angle at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0004" unit="rad2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="P_omega_init" valueReference="21" description="a-priori variance of the angular velocity at the start time" causality="parameter" variability="fixed" initial="exact">
      <Real start="3826086.9565217393" unit="rad2/s2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="score_reference" valueReference="0" description="run the period metrics on theta_ref too (ref_* outputs)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="theta" valueReference="22" description="estimated angle at t + h (delayed posterior predicted over the delay)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="23" description="estimated angular velocity at t + h" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_theta" valueReference="24" description="variance of the angle estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad2"/>
    </ScalarVariable>
    <ScalarVariable name="P_omega" valueReference="25" description="variance of the angular-velocity estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad2/s2"/>
    </ScalarVariable>
    <ScalarVariable name="amplitude_deg" valueReference="26" description="half peak-to-peak angle of the last complete motion period (0 before the first)" causality="output" variability="continuous" initial="calculated">
      <Real unit="deg"/>
    </ScalarVariable>
    <ScalarVariable name="phase_deg" valueReference="27" description="phase from the prior drive peak to the angle peak of the last complete period, 360 deg per motion period (SPEC 6.4; -1 without a drive peak, 0 before the first period)" causality="output" variability="continuous" initial="calculated">
      <Real unit="deg"/>
    </ScalarVariable>
    <ScalarVariable name="period_count" valueReference="2" description="motion periods of the estimate completed so far" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="period_t_peak" valueReference="28" description="time of the angle peak of the last complete period" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="theta_delayed" valueReference="29" description="filter posterior of the angle at t_delayed" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="omega_delayed" valueReference="30" description="filter posterior of the angular velocity at t_delayed" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="t_delayed" valueReference="31" description="time of the posterior: t + h - Ts - floor(delay/Ts)*Ts (the start time before the first update)" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="nis" valueReference="32" description="normalised innovation squared of the last update" causality="output" variability="continuous" initial="calculated">
      <Real unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="ref_amplitude_deg" valueReference="33" description="amplitude_deg computed on theta_ref (score_reference)" causality="output" variability="continuous" initial="calculated">
      <Real unit="deg"/>
    </ScalarVariable>
    <ScalarVariable name="ref_phase_deg" valueReference="34" description="phase_deg computed on theta_ref (score_reference)" causality="output" variability="continuous" initial="calculated">
      <Real unit="deg"/>
    </ScalarVariable>
    <ScalarVariable name="ref_period_count" valueReference="3" description="motion periods of theta_ref completed so far" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="ref_period_t_peak" valueReference="35" description="time of the angle peak of the last complete period of theta_ref" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="cholesky_repairs" valueReference="4" description="UKF samples whose covariance needed symmetrising and jitter" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="joseph_repairs" valueReference="5" description="UKF samples whose posterior was recomputed in Joseph form" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="ekf_fallbacks" valueReference="6" description="UKF samples done by the EKF step" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
