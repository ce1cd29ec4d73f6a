"""Parameter files in each firmware's own format (the formats the ground stations read, per the notes §4).

* PX4: a QGroundControl ``.params`` file: ``#`` header lines, then ``vehicle-id<TAB>component-id<TAB>name<TAB>value
  <TAB>type`` with the MAVLink type (6 INT32, 9 REAL32); QGC's reader needs exactly 5 tab-separated fields.
* ArduPilot: a Mission Planner ``.param`` file: ``NAME,VALUE`` lines sorted by name (also read by MAVProxy, which
  turns the comma into a space); ``#`` lines are comments.
* Betaflight: a CLI snippet to paste: ``batch start``, ``set name = value`` lines (lookup values by name, arrays
  comma-separated), ``batch end``, ``save``; ``simplified_gyro_filter = OFF`` whenever raw filter values of 4.3 or
  later are set, or the slider would overwrite them (4.2 and earlier have no slider).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["write_params", "format_params", "MAV_TYPE"]

#: MAVLink parameter types used by PX4.
MAV_TYPE = {"INT32": 6, "REAL32": 9}
_BF_LOOKUP = {"simplified_gyro_filter": ("OFF", "ON"), "dshot_bidir": ("OFF", "ON"),
              "gyro_lpf1_type": ("PT1", "BIQUAD", "PT2", "PT3"), "gyro_lpf2_type": ("PT1", "BIQUAD", "PT2", "PT3")}


def _num(v) -> str:
    f = float(v)
    return str(int(f)) if f.is_integer() else repr(f)


def _px4(params: dict) -> str:
    from ..firmware.px4 import INTEGER

    head = ["# Onboard parameters for Vehicle 1", "#", "# Stack: PX4 Pro", "# Vehicle: Multi-Rotor",
            "# Written by imuvib advise", "#", "# Vehicle-Id Component-Id Name Value Type"]
    rows = []
    for k in sorted(params):
        if k in INTEGER:
            rows.append(f"1\t1\t{k}\t{int(round(float(params[k])))}\t{MAV_TYPE['INT32']}")
        else:
            rows.append(f"1\t1\t{k}\t{float(params[k]):.18f}\t{MAV_TYPE['REAL32']}")
    return "\n".join(head + rows) + "\n"


def _ardupilot(params: dict) -> str:
    return "".join(f"{k},{_num(params[k])}\n" for k in sorted(params))


def _bf_value(k, v) -> str:
    if k in _BF_LOOKUP and not isinstance(v, str):
        return _BF_LOOKUP[k][int(v)]
    if isinstance(v, (list, tuple)):
        return ",".join(_num(u) for u in v)
    return str(v) if isinstance(v, str) else _num(v)


def _betaflight(params: dict) -> str:
    p = dict(params)
    if any(k.startswith(("gyro_lpf", "rpm_filter_", "dyn_notch_count")) for k in p):
        p.setdefault("simplified_gyro_filter", 0)  # 4.3+ raw values: the slider must be off (4.2 has no slider)
    lines = ["# imuvib advise: gyro filter settings; paste into the Betaflight CLI", "batch start"]
    lines += [f"set {k} = {_bf_value(k, p[k])}" for k in sorted(p, key=lambda k: (k != "simplified_gyro_filter", k))]
    lines += ["batch end", "", "save"]
    return "\n".join(lines) + "\n"


def format_params(params: dict, firmware: str) -> str:
    """The text of the parameter file of ``firmware`` setting ``params`` (name → value).

    Parameters
    ----------
    params : dict
        Parameter name → value.
    firmware : {"px4", "ardupilot", "betaflight"}

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For an unknown firmware.
    """
    fmt = {"px4": _px4, "ardupilot": _ardupilot, "betaflight": _betaflight}.get(firmware)
    if fmt is None:
        raise ValueError(f"unknown firmware {firmware!r}")
    return fmt(params)


def write_params(rec, path) -> Path:
    """Write the parameters of a :class:`~imuvib.advise.Recommendation` as the firmware's own file.

    Parameters
    ----------
    rec : Recommendation
    path : str or Path
        Output file (conventionally ``.params`` for PX4, ``.param`` for ArduPilot, ``.txt`` for Betaflight).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    TypeError
        If ``rec`` has no ``params``/``firmware``.
    """
    if not hasattr(rec, "params") or not hasattr(rec, "firmware"):
        raise TypeError(f"rec must be a Recommendation, got {type(rec).__name__}")
    path = Path(path)
    path.write_text(format_params(rec.params, rec.firmware))
    return path
