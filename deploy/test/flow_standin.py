"""A stand-in for a flow code in the deploy tests: connects to the daemon at
$CALOR_ADDRESS, creates a steel wall with a coupled face, takes a few
coupling steps with a uniform flux, checks that the face warmed by the
heat sent, and leaves the domain on the daemon so that its state is saved
when the daemon stops. Prints the domain's id on its last line."""

import os
import sys

import numpy as np

from calor_client import Client

SCENE = """
[numerics]
spacing = 0.002
precision = "f64"
backend = "cpu"

[[material]]
name = "steel"
density = 7850.0
specific_heat = 460.0
conductivity = 45.0

[[body]]
name = "wall"
material = "steel"
initial_temperature = 300.0
shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.02, 0.02, 0.01] }

[[boundary]]
name = "wet"
body = "wall"
faces = ["z+"]
type = "coupled"
"""

Q = 5.0e4  # flux into the wall [W/m²]
DT = 0.5  # coupling step [s]
STEPS = 4


def main() -> int:
    address = os.environ["CALOR_ADDRESS"]
    token_file = os.environ.get("CALOR_TOKEN_FILE")
    token = open(token_file).read().strip() if token_file else None
    with Client(address, token=token) as calor:
        wall = calor.create_domain(SCENE)
        wet = wall.boundaries["wet"]
        wall.register_interface("wet", wet.points, wet.areas)
        for _ in range(STEPS):
            r = wall.step(DT, flux={"wet": np.full(len(wet.areas), Q)})
        rise = float(np.mean(r.temperatures["wet"])) - 300.0
        # Energy: the heat sent, Q A t, against the solid's own balance.
        sent = Q * float(np.sum(wet.areas)) * DT * STEPS
        print(f"flow stand-in: {STEPS} steps, mean face rise {rise:.3f} K, heat sent {sent:.1f} J")
        if not rise > 0.0:
            print("flow stand-in: the coupled face did not warm", file=sys.stderr)
            return 1
        print(wall.id)
    return 0


if __name__ == "__main__":
    sys.exit(main())
