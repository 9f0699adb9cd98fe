<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="marths_controller" guid="{0c405c65-8ec1-8573-955e-e7712132ee32}" description="RCHP actuator controller (Xie et al. 2025): Glover-McFarlane H-infinity loop shaping + polynomial extrapolation, with open-loop, H-infinity-only and LQG modes" version="0.1.0" generationTool="marths" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="marths_controller" needsExecutionTool="false" canHandleVariableCommunicationStepSize="false" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="mm2">
      <BaseUnit m="2" factor="1e-6"/>
    </Unit>
    <Unit name="mm">
      <BaseUnit m="1" factor="0.001"/>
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
    <ScalarVariable name="mode" valueReference="0" description="control law: 0 open loop (u = x_target), 1 H-infinity loop shaping alone, 2 RCHP (loop shaping + polynomial extrapolation), 3 LQG (reconstruction of the benchmark&apos;s baseline)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="3" start="2"/>
    </ScalarVariable>
    <ScalarVariable name="w1_1_b1" valueReference="1" description="W1_1 = (b1 s + b0)/(s + a0): b1" causality="parameter" variability="fixed" initial="exact">
      <Real start="22.5"/>
    </ScalarVariable>
    <ScalarVariable name="w1_1_b0" valueReference="2" description="W1_1: b0" causality="parameter" variability="fixed" initial="exact">
      <Real start="520.0"/>
    </ScalarVariable>
    <ScalarVariable name="w1_1_a0" valueReference="3" description="W1_1: a0 (&gt; 0: a stable near-integrator)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="w1_2_b1" valueReference="4" description="W1_2 = (b1 s + b0)/(s + a0): b1" causality="parameter" variability="fixed" initial="exact">
      <Real start="2.8"/>
    </ScalarVariable>
    <ScalarVariable name="w1_2_b0" valueReference="5" description="W1_2: b0" causality="parameter" variability="fixed" initial="exact">
      <Real start="400.0"/>
    </ScalarVariable>
    <ScalarVariable name="w1_2_a0" valueReference="6" description="W1_2: a0 (&gt; 0)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="w2_1_c1" valueReference="7" description="W2_1 = (c1 s + 1)/(d1 s + 1): c1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.057"/>
    </ScalarVariable>
    <ScalarVariable name="w2_1_d1" valueReference="8" description="W2_1: d1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.04"/>
    </ScalarVariable>
    <ScalarVariable name="w2_2_c1" valueReference="9" description="W2_2 = (c1 s + 1)/(d1 s + 1): c1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0425"/>
    </ScalarVariable>
    <ScalarVariable name="w2_2_d1" valueReference="10" description="W2_2: d1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.028"/>
    </ScalarVariable>
    <ScalarVariable name="gamma_factor" valueReference="11" description="gamma = gamma_factor * gamma_min (&gt; 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.1"/>
    </ScalarVariable>
    <ScalarVariable name="pe_order" valueReference="12" description="order of the polynomial extrapolation (0: off; up to 8, higher orders amplify noise)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="8" start="2"/>
    </ScalarVariable>
    <ScalarVariable name="pe_delay_1" valueReference="13" description="extrapolation horizon of actuator 1 (0: the designed loop&apos;s delay tau_1)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="pe_delay_2" valueReference="14" description="extrapolation horizon of actuator 2 (0: tau_2)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="delay_band" valueReference="15" description="band over which tau_i = mean of -phase(T_ii)/w is taken" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" min="0.0" start="100.0"/>
    </ScalarVariable>
    <ScalarVariable name="sample_time" valueReference="16" description="the controller&apos;s sample time: every doStep is a whole number of samples" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0009765625"/>
    </ScalarVariable>
    <ScalarVariable name="target_sample_time" valueReference="17" description="period of the target samples the extrapolation works on (0: sample_time)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="lqg_q_integral" valueReference="18" description="LQG weight on the integrated tracking error (per mm2 s2)" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="1000000.0"/>
    </ScalarVariable>
    <ScalarVariable name="lqg_q_output" valueReference="19" description="LQG weight on the measured displacement (per mm2)" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="lqg_r_input" valueReference="20" description="LQG weight on the command (per mm2)" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="lqg_w_process" valueReference="21" description="LQG Kalman filter: process-noise variance on the command per sample" causality="parameter" variability="fixed" initial="exact">
      <Real unit="mm2" min="0.0" start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="lqg_v_measurement" valueReference="22" description="LQG Kalman filter: measurement-noise variance" causality="parameter" variability="fixed" initial="exact">
      <Real unit="mm2" min="0.0" start="0.00015"/>
    </ScalarVariable>
    <ScalarVariable name="lqg_feedforward" valueReference="23" description="LQG: fraction (0..1) of the static reference feedforward" causality="parameter" variability="fixed" initial="exact">
      <Real min="0.0" max="1.0" start="0.8"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h11_gain" valueReference="24" description="numerator gain of H11 (actuator 1 command -&gt; actuator 1 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="2165.2"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h21_gain" valueReference="25" description="numerator gain of H21 (actuator 1 command -&gt; actuator 2 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="349.95"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h12_gain" valueReference="26" description="numerator gain of H12 (actuator 2 command -&gt; actuator 1 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="4539400.0"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h22_gain" valueReference="27" description="numerator gain of H22 (actuator 2 command -&gt; actuator 2 displacement)" causality="parameter" variability="fixed" initial="exact">
      <Real start="19238000.0"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_zero_1" valueReference="28" description="first zero of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-753.9822368615503"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_zero_2" valueReference="29" description="second zero of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-565.4866776461628"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_pole_1" valueReference="30" description="first real pole of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-16.6504410640259"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h1_pole_2" valueReference="31" description="second real pole of H11 and H21, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-251.32741228718345"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h12_zero" valueReference="32" description="zero of H12, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-18.84955592153876"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h22_zero" valueReference="33" description="zero of H22, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-31.41592653589793"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h2_pole_1" valueReference="34" description="first real pole of H12 and H22, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-21.991148575128552"/>
    </ScalarVariable>
    <ScalarVariable name="plant_h2_pole_2" valueReference="35" description="second real pole of H12 and H22, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-116.23892818282236"/>
    </ScalarVariable>
    <ScalarVariable name="plant_frame_pole_re" valueReference="36" description="real part of the frame pole pair shared by all entries, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="-314.1592653589793"/>
    </ScalarVariable>
    <ScalarVariable name="plant_frame_pole_im" valueReference="37" description="imaginary part (&gt; 0) of the frame pole pair, rad/s" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="395.8406743523139"/>
    </ScalarVariable>
    <ScalarVariable name="x_target_1" valueReference="38" description="actuator 1 target displacement" causality="input" variability="continuous">
      <Real unit="mm" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="x_target_2" valueReference="39" description="actuator 2 target displacement" causality="input" variability="continuous">
      <Real unit="mm" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="x_meas_1" valueReference="40" description="actuator 1 measured displacement" causality="input" variability="continuous">
      <Real unit="mm" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="x_meas_2" valueReference="41" description="actuator 2 measured displacement" causality="input" variability="continuous">
      <Real unit="mm" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="u_1" valueReference="42" description="actuator 1 command" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="u_2" valueReference="43" description="actuator 2 command" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_hat_1" valueReference="44" description="controller&apos;s estimate of actuator 1 (Kalman for LQG, the measurement otherwise)" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_hat_2" valueReference="45" description="controller&apos;s estimate of actuator 2" causality="output" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_ref_1" valueReference="46" description="the reference the feedback tracks at this sample: the extrapolated target (RCHP), else the target" causality="local" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="x_ref_2" valueReference="47" description="the reference the feedback tracks at this sample: the extrapolated target (RCHP), else the target" causality="local" variability="continuous" initial="calculated">
      <Real unit="mm"/>
    </ScalarVariable>
    <ScalarVariable name="gamma_min" valueReference="48" description="sqrt(1 + rho(XZ)) of the shaped plant (0 for modes 0 and 3)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="gamma" valueReference="49" description="gamma of the central controller" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="tau_1" valueReference="50" description="extrapolation horizon of actuator 1" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="tau_2" valueReference="51" description="extrapolation horizon of actuator 2" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="eta_1" valueReference="52" description="tau_1 / target_sample_time" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="eta_2" valueReference="53" description="tau_2 / target_sample_time" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="pe_window" valueReference="54" description="target samples the extrapolating polynomial is least-squares fitted to (0 up to pe_order + 1: the Lagrange polynomial through pe_order + 1 samples, the paper&apos;s eq. 17)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="256" start="12"/>
    </ScalarVariable>
    <ScalarVariable name="startup_time" valueReference="55" description="the feedback laws&apos; reference fades in from zero over this time at the start (raised cosine), so a target that does not start at rest is not met with a kick (0: no fade-in)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" max="60.0" start="0.25"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="43" dependencies="39 40 41 42" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="44" dependencies="39 40 41 42" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="45" dependencies="41 42" dependenciesKind="dependent dependent"/>
      <Unknown index="46" dependencies="41 42" dependenciesKind="dependent dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>