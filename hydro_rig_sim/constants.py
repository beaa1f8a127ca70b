"""Constants shared by the core, the ROS shell and the bag tools: each defined once here."""

import math

#: Standard atmosphere [Pa]: the default ambient pressure added to gauge pressures on
#: absolute-pressure interfaces (sensor_msgs/FluidPressure), and the reference of free air.
ATMOSPHERIC_PRESSURE = 101325.0

#: The two command inputs, in the order commands -> valves.
INPUTS = ('prv', 'bdcv')
#: The command topic of each input (relative to the node namespace): the node's command
#: subscriptions (interface/topics.py) and the topics lockstep may wait for (lockstep_barrier.py).
COMMAND_TOPICS = {'prv': 'prv/command', 'bdcv': 'bdcv/command'}

#: Lower end of the PRV setpoint range [Pa gauge]; the upper end is RigParameters.p_prv_max.
PRV_SETPOINT_MIN = 0.0

#: BDCV spool command range [-]: +1 supply->A, B->tank; 0 closed; -1 reversed.
BDCV_COMMAND_RANGE = (-1.0, 1.0)

#: Emulated sensors: pressure transmitters then flow meters.
PRESSURE_SENSORS = ('p_a', 'p_b', 'p_prv')
FLOW_SENSORS = ('q_a', 'q_b')
SENSOR_NAMES = PRESSURE_SENSORS + FLOW_SENSORS


def command_limits(name: str, p_prv_max: float) -> tuple:
    """(low, high) of command input ``name`` ('prv' [Pa gauge] or 'bdcv' [-])."""
    if name == 'prv':
        return (PRV_SETPOINT_MIN, p_prv_max)
    if name == 'bdcv':
        return BDCV_COMMAND_RANGE
    raise KeyError(f'unknown command input {name!r} (known: {", ".join(INPUTS)})')


def check_command(name: str, value: float, p_prv_max: float) -> tuple:
    """
    Return (the value to apply, None), or the rule's verdict on a command of input ``name``.

    A value that is not finite is refused: (None, why); one outside ``command_limits`` is
    clamped: (the nearest limit, why). The node's topics, the console and the emulator share it.
    """
    low, high = command_limits(name, p_prv_max)
    if not math.isfinite(value):
        return None, f'{value} is not finite: rejected, last valid command stays'
    if not low <= value <= high:
        return min(max(value, low), high), f'{value:g} outside [{low:g}, {high:g}]: clamped'
    return value, None


#: Sample (tick) rates the emulator accepts [Hz], node and offline tools alike.
SAMPLE_RATE_RANGE_HZ = (1.0, 1.0e5)

#: hardware_id of every DiagnosticStatus the rig emits (/diagnostics and the fault labels).
HARDWARE_ID = 'hydro_rig_sim'
#: diagnostic_msgs/DiagnosticStatus levels (bytes in the message).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
