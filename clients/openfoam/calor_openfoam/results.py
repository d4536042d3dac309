"""Results of a coupled (or monolithic) run along the fluid's interface patch.

``calor-openfoam-interface --case DIR``: writes ``interface.csv`` with the
columns ``time,x,y,z,T,q``, one row per face of the patch at every written
time (t > 0): T the wall temperature [K] (the patch value of the fluid's
T), q the wall heat flux into the fluid [W/m²] (OpenFOAM's ``wallHeatFlux``,
which is positive into the fluid).

:func:`heat_history` reads the per-step heat rates that a case's
``surfaceFieldValue`` function objects log (``areaIntegrate`` of
``wallHeatFlux`` on the patch) [W].
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import sys
from typing import Dict, List, Tuple

import numpy as np

from . import foam


def interface_rows(case: str, region: str = "fluid", patch: str = "interface") -> List[Tuple]:
    mesh = os.path.join(case, "constant", region, "polyMesh") if region != "region0" else \
        os.path.join(case, "constant", "polyMesh")
    centres, _ = foam.read_poly_patch(mesh, patch)
    n = len(centres)
    rows = []
    for t, name in foam.time_folders(case):
        d = os.path.join(case, name, region) if region != "region0" else os.path.join(case, name)
        if t <= 0 or not os.path.exists(os.path.join(d, "wallHeatFlux")):
            continue
        temp = foam.read_patch_values(os.path.join(d, "T"), patch, n)
        q = foam.read_patch_values(os.path.join(d, "wallHeatFlux"), patch, n)
        for k in range(n):
            rows.append((t, *centres[k], temp[k], q[k]))
    return rows


def write_interface_csv(case: str, out: str, region: str = "fluid", patch: str = "interface") -> int:
    rows = interface_rows(case, region, patch)
    with open(out, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["time", "x", "y", "z", "T", "q"])
        for r in rows:
            w.writerow([f"{r[0]:.9g}"] + [f"{v:.10g}" for v in r[1:]])
    return len(rows)


def read_interface_csv(path: str) -> Dict[float, np.ndarray]:
    """time → array (faces, 5) of x, y, z, T, q, sorted by x."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    out = {}
    for t in np.unique(data[:, 0]):
        rows = data[data[:, 0] == t][:, 1:]
        out[float(t)] = rows[np.argsort(rows[:, 0], kind="stable")]
    return out


def heat_history(case: str, region: str, name: str) -> Tuple[np.ndarray, np.ndarray]:
    """(times [s], heat rate [W]) logged by the function object ``name`` of
    ``region`` (every restart's file, later ones replacing earlier times)."""
    rows: Dict[float, float] = {}
    pattern = os.path.join(case, "postProcessing", region, name, "*", "surfaceFieldValue.dat")
    for path in sorted(glob.glob(pattern), key=lambda p: float(os.path.basename(os.path.dirname(p)))):
        for line in open(path, encoding="utf-8"):
            if line.startswith("#") or not line.strip():
                continue
            t, v = line.split()[:2]
            rows[float(t)] = float(v)
    ts = np.array(sorted(rows))
    return ts, np.array([rows[t] for t in ts])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="calor-openfoam-interface", description=__doc__.split("\n\n")[1])
    p.add_argument("--case", required=True)
    p.add_argument("--region", default="fluid")
    p.add_argument("--patch", default="interface")
    p.add_argument("--out", help="default: CASE/interface.csv")
    a = p.parse_args(argv)
    out = a.out or os.path.join(a.case, "interface.csv")
    try:
        n = write_interface_csv(a.case, out, a.region, a.patch)
    except foam.FoamFormatError as e:
        print(f"calor-openfoam-interface: {e}", file=sys.stderr)
        return 1
    print(f"calor-openfoam-interface: {n} rows to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
