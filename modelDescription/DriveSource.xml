<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="DriveSource" guid="{4bee41a2-3550-8873-cf13-8402450c78d6}" description="Drive voltage source of the coupled systems: sine or linear frequency sweep with an optional cut-off, and its time derivative" generationTool="fmu-estimator 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="DriveSource" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="Hz"/>
    <Unit name="V"/>
    <Unit name="V/s"/>
    <Unit name="rad"/>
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
    <ScalarVariable name="waveform" valueReference="0" description="1 sine at frequency, 2 frequency schedule (piecewise linear through the knots of schedule)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <ScalarVariable name="offset" valueReference="0" description="DC offset of the drive" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="amplitude" valueReference="1" description="amplitude of the sine" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="frequency" valueReference="2" description="frequency of the sine (waveform 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1700" unit="Hz" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="schedule" valueReference="0" description="waveform 2: frequency knots t0:f0,t1:f1,... [s:Hz], t0 = 0, times increasing; piecewise linear, constant after the last" causality="parameter" variability="fixed" initial="exact">
      <String start="0:1700"/>
    </ScalarVariable>
    <ScalarVariable name="phase" valueReference="3" description="phase of the sine at t = 0" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="t_cut" valueReference="4" description="cut-off time: from t &gt;= t_cut on u = v_after, du = 0 (default: never)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e30" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="v_after" valueReference="5" description="drive voltage after the cut-off" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="noise_sigma" valueReference="6" description="standard deviation of the drive amplifier's white noise added to u" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="V" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="seed" valueReference="1" description="seed of the noise generator" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="7" description="drive voltage at the instance time" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="du" valueReference="8" description="time derivative of the drive voltage" causality="output" variability="continuous" initial="calculated">
      <Real unit="V/s"/>
    </ScalarVariable>
    <ScalarVariable name="f" valueReference="9" description="instantaneous drive frequency (before the cut-off)" causality="output" variability="continuous" initial="calculated">
      <Real unit="Hz"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
