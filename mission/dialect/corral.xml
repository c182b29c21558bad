<?xml version="1.0"?>
<mavlink>
  <!--
    Corral: the chain-formation steps of a containment-boom deployment (paper section 3,
    issue 11) as MAVLink mission items.

    A boat's mission is built from standard items where one fits:
      MAV_CMD_NAV_WAYPOINT     transit to the boat's perimeter way-point (param2 = acceptance radius);
      MAV_CMD_DO_CHANGE_SPEED  transit speed before the way-points, a slow approach speed before a dock;
      MAV_CMD_NAV_LOITER_UNLIM keep station on the ring once it is closed (the corral itself).
    and from the commands below where none does: nothing in common.xml waits for another
    vehicle, docks with one, pays out a boom or holds as a docking target.

    IDs: 31100-31104, inside common.xml's user-defined MAV_CMD range (31000-31999) but clear
    of its placeholder entries (31000-31014, MAV_CMD_WAYPOINT_USER_1 ... MAV_CMD_USER_5, which
    mavgen would reject as duplicate values) and of every dialect pymavlink ships
    (ardupilotmega uses 42000-42999, ASLUAV 40001-41999). tests/unit/test_dialect.py checks it.

    One message, CORRAL_CHAIN_STATUS (id 31100, clear of every message id pymavlink's
    dialects use), says where each boat is in its step; boats and the station hear it.
  -->
  <include>common.xml</include>
  <enums>
    <enum name="CORRAL_APPROACH_SIDE">
      <description>Which side of the target boat a docking boat comes in on (the boom connector sits at the stern, the camera looks over the bow).</description>
      <entry value="0" name="CORRAL_APPROACH_SIDE_ANY">
        <description>Whichever side the approach path reaches first.</description>
      </entry>
      <entry value="1" name="CORRAL_APPROACH_SIDE_PORT">
        <description>The target's port side.</description>
      </entry>
      <entry value="2" name="CORRAL_APPROACH_SIDE_STARBOARD">
        <description>The target's starboard side.</description>
      </entry>
      <entry value="3" name="CORRAL_APPROACH_SIDE_STERN">
        <description>Over the target's stern, where its boom connector is.</description>
      </entry>
    </enum>
    <enum name="CORRAL_CHAIN_STATE">
      <description>Where a boat is in its chain-formation step (CORRAL_CHAIN_STATUS.state).</description>
      <entry value="0" name="CORRAL_CHAIN_STATE_IDLE">
        <description>Not in a chain step (no mission, not in AUTO, or on a plain item before the formation).</description>
      </entry>
      <entry value="1" name="CORRAL_CHAIN_STATE_TRANSIT">
        <description>Driving to its perimeter way-point.</description>
      </entry>
      <entry value="2" name="CORRAL_CHAIN_STATE_WAITING_START">
        <description>On MAV_CMD_CORRAL_WAIT_FORMATION_START: keeping station until the station starts the formation.</description>
      </entry>
      <entry value="3" name="CORRAL_CHAIN_STATE_DOCK_APPROACH">
        <description>Docking: approaching the partner on its GPS reports (outer loop B), or waiting for it to hold.</description>
      </entry>
      <entry value="4" name="CORRAL_CHAIN_STATE_DOCK_SERVO">
        <description>Docking: the camera has the partner, visual servoing (outer loop A).</description>
      </entry>
      <entry value="5" name="CORRAL_CHAIN_STATE_LATCHED">
        <description>The dock made contact with the partner (its latch holds).</description>
      </entry>
      <entry value="6" name="CORRAL_CHAIN_STATE_SEPARATING">
        <description>On MAV_CMD_CORRAL_NAV_SEPARATE: driving away from the partner while the boom pays out.</description>
      </entry>
      <entry value="7" name="CORRAL_CHAIN_STATE_HOLDING_TARGET">
        <description>On MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET: keeping station with a steady heading, ready as the docking target of the partner.</description>
      </entry>
      <entry value="8" name="CORRAL_CHAIN_STATE_RING_CLOSED">
        <description>The last dock (MAV_CMD_CORRAL_NAV_CLOSE_RING) made contact: the ring is closed.</description>
      </entry>
      <entry value="9" name="CORRAL_CHAIN_STATE_DONE">
        <description>The chain steps are over: keeping station on the ring.</description>
      </entry>
      <entry value="10" name="CORRAL_CHAIN_STATE_FAILED">
        <description>The step failed (the reason went out as STATUSTEXT "Chain: ..."); the boat keeps station clear of its partner.</description>
      </entry>
    </enum>
    <enum name="MAV_CMD">
      <entry value="31100" name="MAV_CMD_CORRAL_WAIT_FORMATION_START" hasLocation="false" isDestination="false">
        <description>Keep station where the boat is until the monitoring station starts the chain formation. Put it after the NAV_WAYPOINT that brings the boat to its perimeter way-point. The station's start is this same command sent as COMMAND_LONG (param1 the same formation id); it releases every boat waiting on this item. No standard command waits for an operator's go.</description>
        <param index="1" label="Formation" minValue="0" maxValue="255" increment="1" default="0">Formation id: the start command must carry the same number (several formations on one network).</param>
        <param index="2" label="Timeout" units="s" minValue="0" default="0">Give up (mission fails, the boat keeps station) after this long; 0 waits for ever.</param>
      </entry>
      <entry value="31101" name="MAV_CMD_CORRAL_NAV_DOCK" hasLocation="true" isDestination="true">
        <description>Dock with system N: drive to its expected position by GPS until the camera has it, then close in by visual servoing and latch (paper sections 3 and 4). The boat follows N's own position messages once it hears them; the item's position is the planned one, used until then. The item is reached when the latch holds. A DO_CHANGE_SPEED before it sets the approach speed.</description>
        <param index="1" label="Target system" minValue="1" maxValue="255" increment="1">MAVLink system id of the boat to dock with.</param>
        <param index="2" label="Timeout" units="s" minValue="0" default="300">Give up (mission fails, the boat keeps station clear of the target) after this long; 0 never gives up.</param>
        <param index="3" label="Approach side" enum="CORRAL_APPROACH_SIDE" default="0">Side of the target to come in on.</param>
        <param index="5" label="Latitude">Planned latitude of the target.</param>
        <param index="6" label="Longitude">Planned longitude of the target.</param>
      </entry>
      <entry value="31102" name="MAV_CMD_CORRAL_NAV_SEPARATE" hasLocation="true" isDestination="true">
        <description>Undock and drive to this point while the boom pays out between the two boats. Not a plain NAV_WAYPOINT: it releases the latch first, drives slowly enough for the boom to unreel, and fails if the boom runs out before the point is reached.</description>
        <param index="1" label="Boom length" units="m" minValue="0" default="0">Boom expected to unreel; the point should lie about this far from the partner. 0: do not check.</param>
        <param index="2" label="Speed" units="m/s" minValue="0" default="0">Speed while paying out; 0 keeps the current speed.</param>
        <param index="3" label="Accept radius" units="m" minValue="0" default="0">Reached within this distance of the point; 0 uses the vehicle's default.</param>
        <param index="5" label="Latitude">Latitude of the point to separate to.</param>
        <param index="6" label="Longitude">Longitude of the point to separate to.</param>
      </entry>
      <entry value="31103" name="MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET" hasLocation="true" isDestination="true">
        <description>Keep station here with a steady heading as the docking target of the next boat in the chain, until that boat reports it has latched. Not NAV_LOITER_UNLIM: it ends, when the partner has docked, and it holds a heading so the partner's camera sees the same side.</description>
        <param index="1" label="Docking system" minValue="0" maxValue="255" increment="1" default="0">MAVLink system id of the boat expected to dock; 0 any.</param>
        <param index="2" label="Timeout" units="s" minValue="0" default="0">Give up (mission fails, the boat keeps station) after this long; 0 waits for ever.</param>
        <param index="4" label="Heading" units="deg" minValue="0" maxValue="360" default="NaN">Heading to hold (true north); NaN keeps the heading at arrival.</param>
        <param index="5" label="Latitude">Latitude to hold.</param>
        <param index="6" label="Longitude">Longitude to hold.</param>
      </entry>
      <entry value="31104" name="MAV_CMD_CORRAL_NAV_CLOSE_RING" hasLocation="true" isDestination="true">
        <description>The last dock: latch onto the free end of the chain's first boat, which closes the ring. Docks as MAV_CMD_CORRAL_NAV_DOCK does; a separate command because reaching it means the boom encloses the spill, which the station reports.</description>
        <param index="1" label="Target system" minValue="1" maxValue="255" increment="1">MAVLink system id of the chain's first boat.</param>
        <param index="2" label="Timeout" units="s" minValue="0" default="300">Give up (mission fails, the boat keeps station) after this long; 0 never gives up.</param>
        <param index="3" label="Approach side" enum="CORRAL_APPROACH_SIDE" default="3">Side of the target to come in on.</param>
        <param index="5" label="Latitude">Planned latitude of the target.</param>
        <param index="6" label="Longitude">Planned longitude of the target.</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="31100" name="CORRAL_CHAIN_STATUS">
      <description>A boat's chain-formation step, broadcast by every boat at 2 Hz and on every change, so the station and the neighbours follow the chain (a docking boat waits for its target's HOLDING_TARGET, a holding boat for its docker's LATCHED). Id 31100, the number of the first chain command, is used by no dialect pymavlink ships.</description>
      <field type="uint8_t" name="formation_id">Formation id of the mission's MAV_CMD_CORRAL_WAIT_FORMATION_START (0 when the mission has none).</field>
      <field type="uint16_t" name="seq" invalid="UINT16_MAX">Sequence number of the mission item being run (UINT16_MAX: none).</field>
      <field type="uint16_t" name="command" enum="MAV_CMD">MAV_CMD of the item being run (0: none).</field>
      <field type="uint8_t" name="state" enum="CORRAL_CHAIN_STATE">Where the boat is in its step.</field>
      <field type="uint8_t" name="partner">System id of the boat this step concerns (docking with, waiting for, holding for, separating from); 0 none or any.</field>
      <field type="uint8_t" name="progress" units="%">Progress of a dock (0-24 approach, 25 acquired, 50-99 servo, 100 contact, as the dock command reports it); 0 otherwise.</field>
    </message>
  </messages>
</mavlink>
