"""A stand-in for a flow code in the deploy tests: connects to the daemon at
$CALOR_ADDRESS, creates a steel wall with a coupled face, takes a few
coupling steps with a uniform flux, checks that the face warmed by the
heat sent, and leaves the domain on the daemon so that its state is saved
when the daemon stops. Prints the domain's id on its last line."""

import os
import pathlib
import sys

import numpy as np

from calor_client import Client

# The wall: scenes/coupled-wall.toml of the repository.
SCENE = (pathlib.Path(__file__).resolve().parents[2] / "scenes" / "coupled-wall.toml").read_text()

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
        received = 0.0
        for _ in range(STEPS):
            r = wall.step(DT, flux={"wet": np.full(len(wet.areas), Q)})
            received += r.energy.heat_in
        rise = float(np.mean(r.temperatures["wet"])) - 300.0
        # Energy: the heat sent, Q A t, is what the solid received (the map
        # is conservative to round-off; 1e-9 leaves room for its sums).
        sent = Q * float(np.sum(wet.areas)) * DT * STEPS
        print(f"flow stand-in: {STEPS} steps, mean face rise {rise:.3f} K, heat sent {sent:.3f} J, "
              f"received {received:.3f} J")
        if not (rise > 0.0 and abs(received - sent) <= 1e-9 * sent):
            print("flow stand-in: the face did not warm, or the heat received is not the heat sent", file=sys.stderr)
            return 1
        print(wall.id)
    return 0


if __name__ == "__main__":
    sys.exit(main())
