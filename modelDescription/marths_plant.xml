<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="marths_plant" guid="{d66d0776-73e8-8cd6-89fb-d3df3d4857e0}" description="Virtual laboratory of the maRTHS benchmark: two servo-hydraulic actuators, coupler and specimen (nominal or uncertain plant), sensor noise, interface reconstruction, specimen restoring force" version="0.1.0" generationTool="marths" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="marths_plant" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="mm">
      <BaseUnit m="1" factor="0.001"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="mm2">
      <BaseUnit m="2" factor="1e-6"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="V">
      <BaseUnit kg="1" m="2" s="-3" A="-1"/>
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
    <ScalarVariable name="uncertain" valueReference="0" description="sample a perturbed plant (benchmark uncertainty model) instead of the nominal one" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="plant_seed" valueReference="1" description="seed of that sample" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2147483647" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="noise" valueReference="2" description="add sensor noise to x_meas" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="noise_seed" valueReference="3" description="seed of the sensor noise" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2147483647" start="123"/>
    </ScalarVariable>
    <ScalarVariable name="noise_std" valueReference="4" description="noise standard deviation per sample" causality="parameter" variability="fixed" initial="exact">
      <Real unit="mm" min="0.0" start="0.012393546707863731"/>
    </ScalarVariable>
    <ScalarVariable name="noise_sample_time" valueReference="5" description="period of the noise samples (held in between)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0009765625"/>
    </ScalarVariable>
    <ScalarVariable name="estimator" valueReference="6" description="how x_act_est is estimated: 0 the raw measurement, 1 a steady-state Kalman estimator on the nominal plant" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="1" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="estimator_q" valueReference="7" description="the Kalman estimator&apos;s process-noise variance on the command" causality="parameter" variability="fixed" initial="exact">
      <Real unit="mm2" min="0.0" start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="force_sample_time" valueReference="8" description="period of the specimen&apos;s backward differences (the force is held in between)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0009765625"/>
    </ScalarVariable>
    <ScalarVariable name="unc_h1_zeros" valueReference="9" description="relative standard deviation of the H11/H21 zeros" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="0.055"/>
    </ScalarVariable>
    <ScalarVariable name="unc_h1_poles" valueReference="10" description="relative standard deviation of the H11/H21 real poles" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="0.06"/>
    </ScalarVariable>
    <ScalarVariable name="unc_h2" valueReference="11" description="relative standard deviation of the H12 and H22 zeros and the H12/H22 real poles" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="0.03"/>
    </ScalarVariable>
    <ScalarVariable name="unc_frame" valueReference="12" description="relative standard deviation of the frame pole pair" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="0.05"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h11_gain" valueReference="13" description="numerator gain of H11 (actuator 1 command -&gt; actuator 1 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="2165.2"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h21_gain" valueReference="14" description="numerator gain of H21 (actuator 1 command -&gt; actuator 2 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="349.95"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h12_gain" valueReference="15" description="numerator gain of H12 (actuator 2 command -&gt; actuator 1 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="4539400.0"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h22_gain" valueReference="16" description="numerator gain of H22 (actuator 2 command -&gt; actuator 2 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="19238000.0"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_zero_1" valueReference="17" description="first zero of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-753.9822368615503"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_zero_2" valueReference="18" description="second zero of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-565.4866776461628"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_pole_1" valueReference="19" description="first real pole of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-16.6504410640259"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_pole_2" valueReference="20" description="second real pole of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-251.32741228718345"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h12_zero" valueReference="21" description="zero of H12, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-18.84955592153876"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h22_zero" valueReference="22" description="zero of H22, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-31.41592653589793"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h2_pole_1" valueReference="23" description="first real pole of H12 and H22, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-21.991148575128552"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h2_pole_2" valueReference="24" description="second real pole of H12 and H22, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-116.23892818282236"/>
    </ScalarVariable>
    <ScalarVariable name="plant_frame_pole_re" valueReference="25" description="real part of the frame pole pair shared by all entries, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-314.1592653589793"/>
    </ScalarVariable>
    <ScalarVariable name="plant_frame_pole_im" valueReference="26" description="imaginary part (&gt; 0) of the frame pole pair, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="395.8406743523139"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h11_gain" valueReference="27" description="numerator gain of H11 (actuator 1 command -&gt; actuator 1 displacement)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="actual_h21_gain" valueReference="28" description="numerator gain of H21 (actuator 1 command -&gt; actuator 2 displacement)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="actual_h12_gain" valueReference="29" description="numerator gain of H12 (actuator 2 command -&gt; actuator 1 displacement)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="actual_h22_gain" valueReference="30" description="numerator gain of H22 (actuator 2 command -&gt; actuator 2 displacement)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="actual_h1_zero_1" valueReference="31" description="first zero of H11 and H21, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h1_zero_2" valueReference="32" description="second zero of H11 and H21, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h1_pole_1" valueReference="33" description="first real pole of H11 and H21, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h1_pole_2" valueReference="34" description="second real pole of H11 and H21, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h12_zero" valueReference="35" description="zero of H12, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h22_zero" valueReference="36" description="zero of H22, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h2_pole_1" valueReference="37" description="first real pole of H12 and H22, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_h2_pole_2" valueReference="38" description="second real pole of H12 and H22, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_frame_pole_re" valueReference="39" description="real part of the frame pole pair shared by all entries, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="actual_frame_pole_im" valueReference="40" description="imaginary part (&gt; 0) of the frame pole pair, rad/s" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="u_1" valueReference="41" description="actuator 1 command" causality="input" variability="continuous">
      <Real unit="mm" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="u_2" valueReference="42" description="actuator 2 command" causality="input" variability="continuous">
      <Real unit="mm" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="x_meas_1" valueReference="43" description="measured actuator 1 displacement" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_meas_2" valueReference="44" description="measured actuator 2 displacement" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_act_est_1" valueReference="45" description="estimated actuator 1 displacement" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_act_est_2" valueReference="46" description="estimated actuator 2 displacement" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_est" valueReference="47" description="interface displacement reconstructed from the estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="theta_est" valueReference="48" description="interface rotation reconstructed from the estimate" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="f_x" valueReference="49" description="specimen restoring force on equation 27 (NS sign convention)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="m_j7" valueReference="50" description="specimen moment on equation 21" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="m_j6" valueReference="51" description="specimen moment on equation 29" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <ScalarVariable name="v_1" valueReference="52" description="command voltage of actuator 1 (limit +-3.8 V)" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="v_2" valueReference="53" description="command voltage of actuator 2 (limit +-3.8 V)" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <ScalarVariable name="saturate_command" valueReference="54" description="drive the valves with the commands clipped at +-3.8 V, as a real rig would (v_i still shows the commanded voltage)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="44" dependencies=""/>
      <Unknown index="45" dependencies=""/>
      <Unknown index="46" dependencies=""/>
      <Unknown index="47" dependencies=""/>
      <Unknown index="48" dependencies=""/>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
      <Unknown index="51" dependencies=""/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies="42" dependenciesKind="dependent"/>
      <Unknown index="54" dependencies="43" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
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
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>