<?xml version="1.0"?>
<!--
  ftc-stack project dialect: the MAVLink "common" set plus the few messages that common has nothing
  suitable for. Generated at first use by ftc_bus.dialect (mavgen, Python, wire protocol 2.0) into a
  cache folder; never into site-packages. The project's own message ids are in the 24-bit MAVLink 2
  range, far from any standard id; AOA_SSA is ArduPilot's, copied with its id so that a ground station
  with the ardupilotmega dialect reads it. Units in the "units" attribute, enums beside the field (PX4
  msg style).
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="FTC_FAULT_KIND">
      <description>What an alert is about.</description>
      <entry value="1" name="FTC_FAULT_KIND_DAMAGE"><description>Structural damage (chapter 11 detectors).</description></entry>
      <entry value="2" name="FTC_FAULT_KIND_DISTURBANCE"><description>Unmodelled effect: the fully coupled detector does not converge either.</description></entry>
      <entry value="3" name="FTC_FAULT_KIND_SENSOR"><description>Sensor uncertainty (chapter 12).</description></entry>
      <entry value="4" name="FTC_FAULT_KIND_ACTUATOR"><description>Actuator failure.</description></entry>
      <entry value="5" name="FTC_FAULT_KIND_PARTICIPANT_LOST"><description>A service stopped answering, or its liveliness token went away (or came back: state CLEARED); the FCC lost puts the plant in its safe hold.</description></entry>
      <entry value="6" name="FTC_FAULT_KIND_SAMPLE_LOST"><description>A sample that had to be seen was not.</description></entry>
      <entry value="7" name="FTC_FAULT_KIND_SIMULATION_VALIDITY"><description>The plant left the range its model is valid in (e.g. aero tables extrapolated), or diverged.</description></entry>
      <entry value="8" name="FTC_FAULT_KIND_SECURITY"><description>A command was rejected: unsigned, wrongly signed, replayed or with a stale timestamp (component: 1 + index in ftc_bus.signing.REJECTION_KINDS; statistic: how many since the last such alert).</description></entry>
    </enum>
    <enum name="FTC_FAULT_PATTERN">
      <description>Which failure pattern an alert's detector isolated (figure 2.2: one detector per pattern).</description>
      <entry value="0" name="FTC_FAULT_PATTERN_NONE"><description>Not applicable (damage, bookkeeping alerts).</description></entry>
      <entry value="1" name="FTC_FAULT_PATTERN_LOCK_IN_PLACE"><description>Actuator locked at a constant position (5.1.2).</description></entry>
      <entry value="2" name="FTC_FAULT_PATTERN_HARD_OVER"><description>Actuator ran to a position limit and stays there.</description></entry>
      <entry value="3" name="FTC_FAULT_PATTERN_FLOAT"><description>Actuator lost its drive and is faired (servo input zero).</description></entry>
      <entry value="4" name="FTC_FAULT_PATTERN_UNISOLATED"><description>A fault is certain but no pattern of the bank explains it, or two explain it alike (the text names them); a later alert isolates it.</description></entry>
      <entry value="5" name="FTC_FAULT_PATTERN_SENSOR_BIAS"><description>Sensor bias (2.1.17), constant or times a known signal.</description></entry>
      <entry value="6" name="FTC_FAULT_PATTERN_SENSOR_GAIN"><description>Sensor gain k_s other than 1 (2.1.17).</description></entry>
      <entry value="7" name="FTC_FAULT_PATTERN_CASE_1"><description>Structural damage: the plant model's damage case 1 (the hypothesis the damage front isolated; the text names it).</description></entry>
      <entry value="8" name="FTC_FAULT_PATTERN_CASE_2"><description>Structural damage: the plant model's damage case 2 (the hypothesis the damage front isolated; the text names it).</description></entry>
      <entry value="9" name="FTC_FAULT_PATTERN_CASE_3"><description>Structural damage: the plant model's damage case 3 (the hypothesis the damage front isolated; the text names it).</description></entry>
      <entry value="10" name="FTC_FAULT_PATTERN_CASE_4"><description>Structural damage: the plant model's damage case 4 (the hypothesis the damage front isolated; the text names it).</description></entry>
      <entry value="11" name="FTC_FAULT_PATTERN_CASE_5"><description>Structural damage: the plant model's damage case 5 (the hypothesis the damage front isolated; the text names it).</description></entry>
      <entry value="12" name="FTC_FAULT_PATTERN_CASE_6"><description>Structural damage: the plant model's damage case 6 (the hypothesis the damage front isolated; the text names it).</description></entry>
    </enum>
    <enum name="FTC_ALERT_STATE">
      <entry value="1" name="FTC_ALERT_STATE_RAISED"><description>Condition became true.</description></entry>
      <entry value="2" name="FTC_ALERT_STATE_CLEARED"><description>Condition no longer true.</description></entry>
    </enum>
    <enum name="FTC_RUN_STATE">
      <entry value="1" name="FTC_RUN_STATE_RUNNING"><description>Samples are being produced.</description></entry>
      <entry value="2" name="FTC_RUN_STATE_FINISHED"><description>The last sample was published.</description></entry>
      <entry value="3" name="FTC_RUN_STATE_ABORTED"><description>The run stopped early (time-out, operator stop).</description></entry>
      <entry value="4" name="FTC_RUN_STATE_SAFE_HOLD"><description>The FCC is lost: the plant holds the trim surfaces and throttle, paced by the wall clock, until an FCC answers again.</description></entry>
    </enum>
    <enum name="FTC_CLOCK_MODE">
      <entry value="1" name="FTC_CLOCK_MODE_LOCKSTEP"><description>Plant waits for the FCC answer to every sample.</description></entry>
      <entry value="2" name="FTC_CLOCK_MODE_REALTIME"><description>Plant paced by the wall clock; late answers are counted and the last command held.</description></entry>
    </enum>
    <enum name="FTC_CMD">
      <description>Project commands carried in COMMAND_LONG (user range of command ids).</description>
      <entry value="42700" name="FTC_CMD_SET_DAMAGE">
        <description>Apply or clear a structural damage case in the plant.</description>
        <param index="1" label="Case">Damage case id (model specific; 0 clears all damage).</param>
      </entry>
      <entry value="42701" name="FTC_CMD_SET_SENSOR_FAULT">
        <description>Sensor uncertainty (2.1.17) on any published channel, z = gain·x + bias + drift·t (+ noise), or stuck; gain 1, bias 0, drift 0, noise 0, stuck 0 clears it.</description>
        <param index="1" label="Channel">Index of the channel in the plant-state field order (ftc_bus.messages.PlantState, 0 = u_b_ftps).</param>
        <param index="2" label="Gain">Sensor gain k_s (&gt; 0).</param>
        <param index="3" label="Bias">Bias, in the channel's unit.</param>
        <param index="4" label="Drift">Drift per second, in the channel's unit.</param>
        <param index="5" label="Noise">White-noise standard deviation, in the channel's unit.</param>
        <param index="6" label="Stuck">1: stuck at the value at onset.</param>
      </entry>
      <entry value="42702" name="FTC_CMD_SET_WIND">
        <description>Constant wind and Dryden turbulence in the plant; all zero clears them.</description>
        <param index="1" label="North" units="ft/s">Wind toward north.</param>
        <param index="2" label="East" units="ft/s">Wind toward east.</param>
        <param index="3" label="Down" units="ft/s">Wind downward.</param>
        <param index="4" label="SigmaU" units="ft/s">Turbulence intensity, body x.</param>
        <param index="5" label="SigmaV" units="ft/s">Turbulence intensity, body y.</param>
        <param index="6" label="SigmaW" units="ft/s">Turbulence intensity, body z.</param>
        <param index="7" label="Scale" units="ft">Dryden scale length (0: 1750 ft).</param>
      </entry>
      <entry value="42703" name="FTC_CMD_SET_SENSOR_SIGNAL_BIAS">
        <description>Sensor bias times a known signal, b_f sin(w t) (dissertation (2.1.17), section 12.3), on one channel; keeps the channel's other uncertainty (send it first with FTC_CMD_SET_SENSOR_FAULT). b_f = 0 removes it.</description>
        <param index="1" label="Channel">Index of the published channel (as FTC_CMD_SET_SENSOR_FAULT).</param>
        <param index="2" label="Amplitude">b_f, in the channel's unit.</param>
        <param index="3" label="Frequency" units="rad/s">w.</param>
      </entry>
      <entry value="42704" name="FTC_CMD_SET_WIND_PERIODIC">
        <description>A periodic gust A sin(w t) (t the simulated time) added to the plant's wind, the disturbance model of dissertation chapter 9; keeps the wind's other parts (send them first with FTC_CMD_SET_WIND). Zero amplitudes remove it.</description>
        <param index="1" label="North" units="ft/s">Amplitude toward north.</param>
        <param index="2" label="East" units="ft/s">Amplitude toward east.</param>
        <param index="3" label="Down" units="ft/s">Amplitude downward.</param>
        <param index="4" label="Frequency" units="rad/s">w.</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="52000" name="FTC_ALERT">
      <description>Structured alert for machines; a STATUSTEXT with the same content is sent for humans.</description>
      <field type="uint64_t" name="time_usec" units="us">Sim time of the sample at which the decision was taken.</field>
      <field type="uint64_t" name="onset_usec" units="us">Estimated sim time at which the fault began.</field>
      <field type="uint32_t" name="alert_id">Per-source sequence number of this alert.</field>
      <field type="float" name="statistic">Decision statistic at decision time.</field>
      <field type="float" name="threshold">Threshold the statistic was compared with.</field>
      <field type="uint8_t" name="severity" enum="MAV_SEVERITY">Severity.</field>
      <field type="uint8_t" name="kind" enum="FTC_FAULT_KIND">What the alert is about.</field>
      <field type="uint8_t" name="state" enum="FTC_ALERT_STATE">Raised or cleared.</field>
      <field type="uint8_t" name="component">Component index (0 = whole aircraft; actuator faults: 1 + index in ftc_bus.messages.MONITORED_SERVOS; sensor faults: 1 + index in PlantState.channels(); damage within one control surface: 1 + index in ftc_bus.messages.ACTUATOR_CHANNELS).</field>
      <field type="char[24]" name="source">Which detector or service raised it.</field>
      <extensions/>
      <field type="uint8_t" name="pattern" enum="FTC_FAULT_PATTERN">Isolated failure pattern.</field>
      <field type="float" name="confidence">0..1: share of the healthy model's residual the isolated pattern explains (1 = all); 0 where not applicable.</field>
    </message>
    <message id="52001" name="FTC_SAMPLE_ACK">
      <description>A participant that must see every sample says how far it has got (lockstep credit).</description>
      <field type="uint64_t" name="time_usec" units="us">Sim time of the newest sample fully processed.</field>
      <field type="uint32_t" name="samples_received">Samples received so far in this run.</field>
      <field type="uint32_t" name="samples_missed">Samples detected as missing (gaps in time_usec).</field>
    </message>
    <message id="52002" name="FTC_RUN_STATUS">
      <description>The plant's run clock: published at start, at the end and once per wall second.</description>
      <field type="uint64_t" name="time_usec" units="us">Sim time of the newest published sample.</field>
      <field type="uint32_t" name="period_usec" units="us">Sample period T.</field>
      <field type="uint32_t" name="samples_total">Samples this run will publish (0 = open ended).</field>
      <field type="uint32_t" name="late_answers">Real time: FCC answers that missed their deadline (previous command held).</field>
      <field type="uint8_t" name="state" enum="FTC_RUN_STATE">Run state.</field>
      <field type="uint8_t" name="clock_mode" enum="FTC_CLOCK_MODE">Lockstep or real time.</field>
    </message>
    <message id="11020" name="AOA_SSA">
      <description>Angle of Attack and Side Slip Angle. ArduPilot's message (ardupilotmega.xml, same id, fields and CRC_EXTRA), which common lacks: the plant's air-data vanes, sent in every plant/state bundle.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp (since boot or Unix epoch).</field>
      <field type="float" name="AOA" units="deg">Angle of Attack.</field>
      <field type="float" name="SSA" units="deg">Side Slip Angle.</field>
    </message>
  </messages>
</mavlink>
