<?xml version="1.0"?>
<mavlink>
  <!-- Oceano: a compact MAVLink 2 dialect for small autonomous surface vessels on a     -->
  <!-- 9.6 kbps half-duplex radio link. Message id range: 54000 - 54031.                -->
  <!-- Bit layouts of the packed fields are specified in dialect/codec.py and           -->
  <!-- dialect/c/oceano_codec.h; the two are tested against the same vectors.           -->
  <!-- Frames: positions are local ENU (x east, y north) in metres from the mission      -->
  <!-- origin; headings are ENU yaw, counter-clockwise from east.                         -->
  <include>common.xml</include>
  <version>1</version>
  <enums>
    <enum name="OCEANO_VALID" bitmask="true">
      <description>Validity bit of each measurement in a vessel sample. A clear bit means the sensor had no valid reading (the estimator masks it out).</description>
      <entry value="1" name="OCEANO_VALID_X"><description>Position x (east).</description></entry>
      <entry value="2" name="OCEANO_VALID_Y"><description>Position y (north).</description></entry>
      <entry value="4" name="OCEANO_VALID_VX"><description>Velocity x (east).</description></entry>
      <entry value="8" name="OCEANO_VALID_VY"><description>Velocity y (north).</description></entry>
      <entry value="16" name="OCEANO_VALID_AX"><description>Body-frame surge acceleration.</description></entry>
      <entry value="32" name="OCEANO_VALID_AY"><description>Body-frame sway acceleration.</description></entry>
      <entry value="64" name="OCEANO_VALID_HEADING"><description>Heading (ENU yaw).</description></entry>
      <entry value="128" name="OCEANO_VALID_YAW_RATE"><description>Yaw rate.</description></entry>
    </enum>
    <enum name="OCEANO_WINDOW_FLAGS" bitmask="true">
      <description>Flags of a sub-waypoint window.</description>
      <entry value="1" name="OCEANO_WINDOW_FLAGS_LAST"><description>The window ends the path: after its last point the vessel holds station.</description></entry>
      <entry value="2" name="OCEANO_WINDOW_FLAGS_NEW_PATH"><description>Drop every held point and start this path from this window.</description></entry>
    </enum>
    <enum name="OCEANO_RESULT">
      <description>Result of an uplink message.</description>
      <entry value="0" name="OCEANO_RESULT_ACCEPTED"><description>Accepted and in effect.</description></entry>
      <entry value="1" name="OCEANO_RESULT_GAP"><description>Window rejected: its first index does not follow the points held.</description></entry>
      <entry value="2" name="OCEANO_RESULT_UNKNOWN_PATH"><description>Window rejected: it continues a path the vessel does not hold.</description></entry>
      <entry value="3" name="OCEANO_RESULT_INVALID"><description>Rejected: a field is out of range or inconsistent.</description></entry>
      <entry value="4" name="OCEANO_RESULT_FULL"><description>Window rejected: the vessel cannot hold more points.</description></entry>
      <entry value="5" name="OCEANO_RESULT_DENIED"><description>Rejected in the current state (for example not armed).</description></entry>
    </enum>
    <enum name="OCEANO_GUIDANCE_MODE">
      <description>What a guidance message asks of the vessel.</description>
      <entry value="0" name="OCEANO_GUIDANCE_MODE_PATH"><description>Follow the held sub-waypoints at the given speed reference (heading reference ignored).</description></entry>
      <entry value="1" name="OCEANO_GUIDANCE_MODE_DIRECT"><description>Track the given speed and heading until the validity time runs out, then resume the path.</description></entry>
      <entry value="2" name="OCEANO_GUIDANCE_MODE_HOLD"><description>Hold station at the current position.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="54000" name="OCEANO_SAMPLE">
      <description>One full-resolution vessel sample: position, velocity, body acceleration, heading and yaw rate with one validity bit each, bit-packed into 16 bytes (see dialect/codec.py for the layout).</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sample time since the vessel booted.</field>
      <field type="uint8_t[16]" name="state">Packed state, little-endian bit stream: x, y (22 bit, 1 cm), vx, vy (12 bit, 1 cm/s), ax, ay body (11 bit, 2 cm/s^2), heading (16 bit, 0.01 deg), yaw rate (14 bit, 0.5 mrad/s), validity (8 bit, OCEANO_VALID).</field>
    </message>
    <message id="54001" name="OCEANO_SAMPLE_BATCH">
      <description>Several consecutive samples of one vessel: the first at full resolution, the others delta-coded along the chain at the same resolution with per-batch field widths (see dialect/codec.py). Unused trailing bytes are zero and MAVLink 2 truncates them off the air.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Time of the first sample since the vessel booted.</field>
      <field type="uint8_t" name="count">Number of samples in the batch (1 or more).</field>
      <field type="uint8_t[240]" name="data">Packed bit stream.</field>
    </message>
    <message id="54002" name="OCEANO_ORIGIN">
      <description>Mission origin that local ENU coordinates refer to. The GCS sends it to a vessel (target set); a vessel reports the origin it holds (target 0).</description>
      <field type="uint8_t" name="target_system">System ID (0 for a report).</field>
      <field type="uint8_t" name="target_component">Component ID (0 for a report).</field>
      <field type="int32_t" name="latitude" units="degE7">WGS-84 latitude.</field>
      <field type="int32_t" name="longitude" units="degE7">WGS-84 longitude.</field>
      <field type="int32_t" name="altitude" units="mm">Altitude above the WGS-84 ellipsoid.</field>
    </message>
    <message id="54003" name="OCEANO_PATH_WINDOW">
      <description>A window of consecutive sub-waypoints of one path, local ENU. The first point is absolute, each further point is the difference to the one before it.</description>
      <field type="uint8_t" name="target_system">System ID.</field>
      <field type="uint8_t" name="target_component">Component ID.</field>
      <field type="uint16_t" name="path_id">Path the points belong to.</field>
      <field type="uint16_t" name="first_index">Index of the first point of this window in the path.</field>
      <field type="uint8_t" name="flags" enum="OCEANO_WINDOW_FLAGS" display="bitmask">Window flags.</field>
      <field type="int32_t" name="x" units="cm">First point, east.</field>
      <field type="int32_t" name="y" units="cm">First point, north.</field>
      <field type="uint8_t" name="count">Number of points (1 to 40).</field>
      <field type="uint8_t[200]" name="points">Per point 5 bytes, little-endian: int16 dx cm, int16 dy cm (to the point before; zero for the first), uint8 speed reference in 5 cm/s.</field>
    </message>
    <message id="54004" name="OCEANO_PATH_ACK">
      <description>Which path and points a vessel holds, and where it is along them. Sent in answer to every window, and as a progress report.</description>
      <field type="uint8_t" name="target_system">System ID of the GCS.</field>
      <field type="uint8_t" name="target_component">Component ID of the GCS.</field>
      <field type="uint16_t" name="path_id">Path held (0: none).</field>
      <field type="uint16_t" name="held_first">Index of the first point held.</field>
      <field type="uint16_t" name="held_end">One past the index of the last point held.</field>
      <field type="uint16_t" name="current_index">Index of the point the vessel is heading for.</field>
      <field type="uint8_t" name="result" enum="OCEANO_RESULT">Result for the last window received.</field>
      <field type="uint8_t" name="flags" enum="OCEANO_WINDOW_FLAGS" display="bitmask">OCEANO_WINDOW_FLAGS_LAST when the held points end the path.</field>
    </message>
    <message id="54005" name="OCEANO_GUIDANCE">
      <description>Speed and heading reference from the GCS, valid for a limited time.</description>
      <field type="uint8_t" name="target_system">System ID.</field>
      <field type="uint8_t" name="target_component">Component ID.</field>
      <field type="uint8_t" name="mode" enum="OCEANO_GUIDANCE_MODE">What to do.</field>
      <field type="int16_t" name="speed" units="cm/s">Speed reference through the water.</field>
      <field type="uint16_t" name="heading" units="cdeg">Heading reference, ENU yaw (0 to 35999).</field>
      <field type="uint16_t" name="valid_ms" units="ms">How long the reference holds from reception.</field>
    </message>
    <message id="54006" name="OCEANO_LINK_PLAN">
      <description>The share of the radio channel the GCS assigns to a vessel (or, with target_system 0, to each vessel of slot_order: a fleet that joins gets its slots in one frame): a time-division cycle in which the vessel transmits only inside its slot. A cycle starts when the vessel receives a HEARTBEAT from the GCS (the beacon); the GCS sends one at the start of every cycle and transmits its uplink right after it, before the first vessel slot.</description>
      <field type="uint8_t" name="target_system">System ID.</field>
      <field type="uint8_t" name="target_component">Component ID.</field>
      <field type="uint16_t" name="plan_id">Plan number; a vessel applies a plan once.</field>
      <field type="uint16_t" name="sample_rate" units="cHz">Telemetry sample rate.</field>
      <field type="uint8_t" name="batch_len">Samples per telemetry frame.</field>
      <field type="uint16_t" name="cycle_ms" units="ms">Length of the time-division cycle.</field>
      <field type="uint16_t" name="slot_start_ms" units="ms">Start of this vessel's slot within the cycle.</field>
      <field type="uint16_t" name="slot_len_ms" units="ms">Length of this vessel's slot.</field>
      <field type="uint16_t" name="std_interval_ms" units="ms">Interval of the standard telemetry (GLOBAL_POSITION_INT, ATTITUDE); 0 for none.</field>
      <extensions/>
      <field type="uint8_t[8]" name="step_mult">Quantisation step of each measurement of OCEANO_TELEMETRY in coarse mode, as a multiple of its OCEANO_SAMPLE resolution (0 or 1: full resolution; the heading's divides 36000), in OCEANO_VALID order. Tied to each sensor's noise.</field>
      <field type="uint16_t" name="slot_step_ms" units="ms">With target_system 0 (one plan for the vessels of slot_order): the distance from one slot's start to the next's.</field>
      <field type="uint8_t[32]" name="slot_order">With target_system 0: the system ids of consecutive slots, the first's starting at slot_start_ms and the k-th's at slot_start_ms + k * slot_step_ms (0: a slot this message does not address). A vessel not listed ignores the message.</field>
      <field type="uint16_t" name="cell_dm" units="dm">Cell size of the survey lattice the vessel grids its soundings in and sends as OCEANO_DEPTH_CELLS (0: the default, 5 m).</field>
      <field type="uint16_t" name="depth_slot_start_ms" units="ms">Start of the channel's shared depth slot within the cycle (one OCEANO_DEPTH_CELLS frame): the vessel sends its depth cells there only in a cycle whose beacon names it (the HEARTBEAT's custom_mode bits 16-23 hold the system id of the cycle's depth turn; bits 0-15 the cycle in ms).</field>
      <field type="uint16_t" name="depth_slot_len_ms" units="ms">Length of the depth slot (0: no depth slot; the vessel then sends depth frames only when its own slot has room left after its telemetry).</field>
    </message>
    <message id="54007" name="OCEANO_ACK">
      <description>Acknowledges an uplink message other than a window (origin, guidance, link plan).</description>
      <field type="uint8_t" name="target_system">System ID of the GCS.</field>
      <field type="uint8_t" name="target_component">Component ID of the GCS.</field>
      <field type="uint32_t" name="msgid">Message id acknowledged.</field>
      <field type="uint16_t" name="ref">Its reference (plan id; 0 for others).</field>
      <field type="uint8_t" name="result" enum="OCEANO_RESULT">Result.</field>
    </message>
    <message id="54008" name="OCEANO_TELEMETRY">
      <description>A vessel's telemetry of one cycle: its status (mode, armed, failsafe, path progress: what a HEARTBEAT and an OCEANO_PATH_ACK would say) and several consecutive samples, the first absolute, the others as residuals against a prediction both ends compute, Rice coded; each measurement at the step of the link plan (coarse) or at full resolution. See dialect/telemetry_codec.py for the layout. Unused trailing bytes are zero and MAVLink 2 truncates them off the air.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Time of the first sample since the vessel booted.</field>
      <field type="uint8_t[248]" name="data">Packed bit stream.</field>
    </message>
    <message id="54009" name="OCEANO_JOIN_WINDOW">
      <description>Sent by the GCS right after its beacon (the HEARTBEAT that starts a cycle): where in this cycle vessels without a slot may ask for one, and which vessels it has heard and given a slot (their OCEANO_LINK_PLAN is on its way: they stop asking). A vessel without a slot sends its HEARTBEAT in one minislot of the window, chosen at random after a random number of windows (binary exponential backoff).</description>
      <field type="uint8_t" name="target_system">0: every vessel.</field>
      <field type="uint8_t" name="target_component">0: every component.</field>
      <field type="uint16_t" name="plan_id">The plan in force on the channel.</field>
      <field type="uint16_t" name="start_ms" units="ms">Start of the window from the start of the cycle.</field>
      <field type="uint8_t" name="minislots">Number of minislots in the window (0: no window this cycle).</field>
      <field type="uint8_t" name="minislot_ms" units="ms">Length of a minislot.</field>
      <field type="uint8_t[32]" name="joined">System ids given a slot that have not yet confirmed it (0 ends the list).</field>
      <extensions/>
      <field type="uint8_t[16]" name="released">System ids whose slot the GCS released (not heard for long; another vessel may hold it now): a vessel named here that still holds a slot drops it and asks again (0 ends the list).</field>
    </message>
    <message id="54010" name="OCEANO_DEPTH_CELLS">
      <description>Survey cells a vessel closed since its last such frame (depth, 1-sigma, hits, shallowest and deepest sounding of each, in the survey lattice of local ENU cells) and its latest nadir depth: depth at a step tied to the sounder's noise, positions as steps from the cell before, each value as a residual against its neighbours in the frame, Rice coded. See dialect/depth_codec.py for the layout. Sent in the vessel's slot after its telemetry. Unused trailing bytes are zero and MAVLink 2 truncates them off the air.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">When the frame's last cell was closed, since the vessel booted (the telemetry's clock).</field>
      <field type="uint8_t[248]" name="data">Packed bit stream.</field>
    </message>
  </messages>
</mavlink>
