"""A stand-in for OpenFOAM's side of the externalCoupled handshake, for the
adapter's error-path tests: it reads the patch geometry the adapter reads,
then for each exchange writes T.out, removes the lock, and waits for the
lock and T.in to come back.

    fake_foam.py CASE --exchanges N [--extra-faces K] [--nan-at E]
                 [--die-at E] [--pause S]
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from calor_openfoam import foam  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("case")
p.add_argument("--exchanges", type=int, required=True)
p.add_argument("--extra-faces", type=int, default=0)
p.add_argument("--nan-at", type=int, default=-1)
p.add_argument("--die-at", type=int, default=-1)
p.add_argument("--pause", type=float, default=0.05, help="seconds of 'flow solve' per exchange")
p.add_argument("--timeout", type=float, default=30.0)
a = p.parse_args()

folder = os.path.join(a.case, "comms", "fluid", "interface")
lock = os.path.join(a.case, "comms", "OpenFOAM.lock")
_, areas = foam.read_patch_geometry(folder)
open(lock, "w").close()  # OpenFOAM holds the lock while it computes
t_wall = [310.0] * len(areas)
for e in range(a.exchanges):
    time.sleep(a.pause)
    if e == a.die_at:
        sys.exit(3)
    rows = ["# Values: area Twall qDot htc"]
    for k, ar in enumerate(list(areas) + [areas[0]] * a.extra_faces):
        q = "nan" if e == a.nan_at and k == 1 else f"{1000.0 * (t_wall[min(k, len(t_wall) - 1)] - 300.0):.9g}"
        rows.append(f"{ar:.12g} {t_wall[min(k, len(t_wall) - 1)]:.12g} {q} 1000")
    with open(os.path.join(folder, "T.out"), "w") as f:
        f.write("\n".join(rows) + "\n")
    os.remove(lock)
    t0 = time.monotonic()
    while not os.path.exists(lock):
        if time.monotonic() - t0 > a.timeout:
            print(f"fake_foam: no answer within {a.timeout} s", file=sys.stderr)
            sys.exit(4)
        time.sleep(0.005)
    with open(os.path.join(folder, "T.in")) as f:
        vals = [line.split() for line in f if line.strip()]
    assert len(vals) == len(areas) and all(len(v) == 3 and v[1:] == ["0", "1"] for v in vals), vals[:3]
    t_wall = [float(v[0]) for v in vals]
    action = open(lock).read()
    if "writeNow" in action:
        print(f"fake_foam: writeNow after exchange {e}", flush=True)
        break
with open(lock, "w") as f:
    f.write("status=done\n")
print(f"fake_foam: done after {e + 1} exchanges", flush=True)
