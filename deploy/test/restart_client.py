"""The client side of the restart test: a coupled run interrupted by a
daemon restart continues bit for bit.

  restart_client.py --address HOST:PORT start STATE_FILE   # create, step K times, save the id
  restart_client.py --address HOST:PORT finish STATE_FILE  # step K more; compare with 2K uninterrupted steps

Between the two the daemon is stopped with SIGTERM and started again from its
--state-dir. `finish` also waits (bounded) for the daemon to answer again, as
a client that reconnects would."""

import argparse
import pathlib
import sys
import time

import numpy as np

from calor_client import Client

# The wall: scenes/coupled-wall.toml of the repository.
SCENE = (pathlib.Path(__file__).resolve().parents[2] / "scenes" / "coupled-wall.toml").read_text()

K = 3  # coupling steps before and after the restart
DT = 0.5  # [s]


def flux(n, k):
    """A flux that changes from step to step [W/m²]."""
    return np.linspace(2.0e4, 6.0e4, n) * (1.0 + 0.1 * k)


def couple(wall, first):
    wet = wall.boundaries["wet"]
    if first == 0:
        wall.register_interface("wet", wet.points, wet.areas)
    r = None
    for k in range(first, first + K):
        r = wall.step(DT, flux={"wet": flux(len(wet.areas), k)})
    return r.temperatures["wet"]


def connect(address, wait_s):
    until = time.monotonic() + wait_s
    while True:
        c = Client(address)
        try:
            c.domains()
            return c
        except Exception:
            c.close()
            if time.monotonic() > until:
                raise
            time.sleep(0.2)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--address", required=True)
    p.add_argument("phase", choices=["start", "finish"])
    p.add_argument("state_file")
    a = p.parse_args()
    calor = connect(a.address, 30.0)
    with calor:
        if a.phase == "start":
            wall = calor.create_domain(SCENE)
            couple(wall, 0)
            open(a.state_file, "w").write(wall.id)
            print(f"start: domain {wall.id}, {K} steps")
            return 0
        wid = open(a.state_file).read().strip()
        wall = calor.domain(wid, boundaries=["wet"])
        t_resumed = couple(wall, K)
        field_resumed = wall.temperature()
        ref = calor.create_domain(SCENE)
        couple(ref, 0)
        t_ref = couple(ref, K)
        field_ref = ref.temperature()
        ref.delete()
        same = np.array_equal(t_resumed, t_ref) and np.array_equal(field_resumed, field_ref)
        print(f"finish: resumed vs uninterrupted: faces max |diff| {np.max(np.abs(t_resumed - t_ref)):.3e} K, "
              f"field max |diff| {np.max(np.abs(field_resumed - field_ref)):.3e} K, bit for bit: {same}")
        return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
