<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="marths_structure" guid="{a605bcf0-a8e1-8f47-a276-04afb2d1db86}" description="3-storey 3-bay steel frame of the maRTHS benchmark: numerical substructure or whole reference structure, Newmark average acceleration" version="0.1.0" generationTool="marths" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="marths_structure" needsExecutionTool="false" canHandleVariableCommunicationStepSize="false" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="mm">
      <BaseUnit m="1" factor="0.001"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="life cycle of the instance and the model&apos;s informational messages"/>
    <Category name="logStatusWarning" description="messages of calls that return fmi2Warning"/>
    <Category name="logStatusDiscard" description="messages of calls that return fmi2Discard (always logged)"/>
    <Category name="logStatusError" description="messages of calls that return fmi2Error (always logged)"/>
    <Category name="logStatusFatal" description="messages of calls that return fmi2Fatal (always logged)"/>
    <Category name="logAll" description="all of the categories above"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="41.1796875" stepSize="0.0009765625"/>
  <ModelVariables>
    <ScalarVariable name="reference_model" valueReference="0" description="true: the whole reference frame (force inputs ignored); false: the numerical substructure" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="ground_motion" valueReference="1" description="&quot;el-centro&quot;, &quot;kobe&quot;, &quot;morgan-hill&quot; (shipped records), a CSV path (time_s,accel_m_per_s2), or &quot;&quot; to use the input ag" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
    <ScalarVariable name="ground_motion_scale" valueReference="2" description="intensity factor applied to the record (the benchmark&apos;s 40 %)" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="0.4"/>
    </ScalarVariable>
    <ScalarVariable name="integration_step" valueReference="3" description="Newmark time step: every doStep is a whole number of these steps" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0009765625"/>
    </ScalarVariable>
    <ScalarVariable name="ag" valueReference="4" description="ground acceleration (used when ground_motion is &quot;&quot;)" causality="input" variability="continuous">
      <Real unit="m/s2" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="f_x" valueReference="5" description="specimen restoring force on equation 27 (NS sign convention)" causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="m_j7" valueReference="6" description="specimen moment on equation 21 (joint 7 rotation)" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="m_j6" valueReference="7" description="specimen moment on equation 29 (joint 6 rotation)" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="x_target_1" valueReference="8" description="actuator 1 target (coupler kinematics)" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_target_2" valueReference="9" description="actuator 2 target (coupler kinematics)" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="10" description="interface (joint 7) horizontal displacement, 1000 U27" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="theta" valueReference="11" description="interface rotation, -U21" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="x2" valueReference="12" description="storey 2 horizontal displacement, U26" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="theta2" valueReference="13" description="joint 12 rotation, U22" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="x3" valueReference="14" description="storey 3 horizontal displacement, U13" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="theta3" valueReference="15" description="joint 16 rotation, U3" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="ag_applied" valueReference="16" description="ground acceleration applied at this point" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s2"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="9" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="10" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="11" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="12" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="13" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="14" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="15" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="16" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="17" dependencies="5 6 7 8" dependenciesKind="dependent dependent dependent dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>