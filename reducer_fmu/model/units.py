"""The display units of a model file's keys, in SI: multiply a file value by one of these.

A key's name says its unit (``_mm``, ``_um``, ``_deg``, ``_rpm``); :mod:`.keys` gives each
key its scale.
"""
import math

MM = 1e-3
UM = 1e-6
DEG = math.pi / 180.0
RPM = 2.0 * math.pi / 60.0
