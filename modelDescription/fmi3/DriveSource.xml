<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="DriveSource" instantiationToken="{57070735-f27f-3568-f7e6-478d55dda376}" description="Drive voltage source of the coupled systems: sine or linear frequency sweep with an optional cut-off, and its time derivative" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="DriveSource" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="Hz"/>
    <Unit name="V"/>
    <Unit name="V/s"/>
    <Unit name="rad"/>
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
    <Int32 name="waveform" valueReference="1" description="1 sine at frequency, 2 frequency schedule (piecewise linear through the knots of schedule)" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="offset" valueReference="2" description="DC offset of the drive" causality="parameter" variability="fixed" initial="exact" unit="V" start="0"/>
    <Float64 name="amplitude" valueReference="3" description="amplitude of the sine" causality="parameter" variability="fixed" initial="exact" unit="V" start="1"/>
    <Float64 name="frequency" valueReference="4" description="frequency of the sine (waveform 1)" causality="parameter" variability="fixed" initial="exact" unit="Hz" min="0" start="1700"/>
    <String name="schedule" valueReference="5" description="waveform 2: frequency knots t0:f0,t1:f1,... [s:Hz], t0 = 0, times increasing; piecewise linear, constant after the last" causality="parameter" variability="fixed" initial="exact">
      <Start value="0:1700"/>
    </String>
    <Float64 name="phase" valueReference="6" description="phase of the sine at t = 0" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="t_cut" valueReference="7" description="cut-off time: from t &gt;= t_cut on u = v_after, du = 0 (default: never)" causality="parameter" variability="fixed" initial="exact" unit="s" start="1e30"/>
    <Float64 name="v_after" valueReference="8" description="drive voltage after the cut-off" causality="parameter" variability="fixed" initial="exact" unit="V" start="0"/>
    <Float64 name="noise_sigma" valueReference="9" description="standard deviation of the drive amplifier's white noise added to u" causality="parameter" variability="fixed" initial="exact" unit="V" min="0" start="0"/>
    <Int32 name="seed" valueReference="10" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact" min="0" start="1"/>
    <Float64 name="u" valueReference="11" description="drive voltage at the instance time" causality="output" variability="continuous" initial="calculated" unit="V"/>
    <Float64 name="du" valueReference="12" description="time derivative of the drive voltage" causality="output" variability="continuous" initial="calculated" unit="V/s"/>
    <Float64 name="f" valueReference="13" description="instantaneous drive frequency (before the cut-off)" causality="output" variability="continuous" initial="calculated" unit="Hz"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <Output valueReference="13"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
  </ModelStructure>
</fmiModelDescription>
