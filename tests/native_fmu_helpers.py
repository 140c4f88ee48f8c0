"""The native-FMU tests' shared pieces: the relative difference of two output arrays, a script
in a fresh interpreter (run, or start and finish), the speed/torque ramp of the core runs and
the variables of an FMU's model description.

FMU simulations run in fresh interpreters (as in the pythonfmu FMU's tests) and exit normally.
"""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np

from reducer_fmu.model.units import RPM

from conftest import ROOT


def rel_diff(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    scale = np.max(np.abs(b), axis=0)
    scale[scale == 0.0] = 1.0
    return float(np.max(np.max(np.abs(a - b), axis=0) / scale))


def run(script: str, *args, env=None, timeout=300) -> str:
    proc = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc.stdout


def start(script: str, *args, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def finish(p: subprocess.Popen, timeout=300) -> str:
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, err[-4000:]
    return out


def _ramp(n):
    k = np.arange(n + 1)
    return 1000.0 * RPM + 4000.0 * RPM * k / n, 40.0 + 80.0 * k / n


def _variables(fmu):
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.find("ModelVariables"):
        t = next(c for c in sv if c.tag in ("Real", "Integer", "Boolean"))
        out[sv.get("name")] = (sv.get("valueReference"), sv.get("causality"), sv.get("variability"), t.tag,
                               t.get("unit"), t.get("displayUnit"), t.get("min"), t.get("max"))
    return root, out
