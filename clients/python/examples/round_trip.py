"""The coupling step's round trip through the Python client, on a domain the
caller made (``calor bench --coupling --client "python=python round_trip.py"``
runs it on the bench's own domains, after the Rust client)::

    python round_trip.py ADDR DOMAIN_ID BOUNDARY REPEATS

One warm-up step, then REPEATS plain steps of one integrator step each with a
flux per face (numpy arrays, as a flow code holds them); prints the medians
and the fastest: ``round_trip_ms=... min_ms=... server_ms=... transport_ms=...``
(transport: the median of round trip − the daemon's time, per step)."""
import statistics
import sys
import time

import numpy as np

from calor_client import Client


def main(addr: str, domain_id: str, boundary: str, repeats: int) -> None:
    with Client(addr) as client:
        d = client.domain(domain_id, boundaries=[boundary])
        n = d.boundaries[boundary].areas.size
        dt = d.info.time_step
        rtt, server = [], []
        for k in range(repeats + 1):
            q = 1e4 + np.arange(n, dtype=np.float64) + k  # as the Rust client sends
            t0 = time.perf_counter()
            r = d.step(dt, flux={boundary: q})
            elapsed = time.perf_counter() - t0
            if k:  # the first is a warm-up
                rtt.append(elapsed)
                server.append(r.server_seconds)
    print(f"round_trip_ms={1e3 * statistics.median(rtt):.6f} min_ms={1e3 * min(rtt):.6f} "
          f"server_ms={1e3 * statistics.median(server):.6f} "
          f"transport_ms={1e3 * statistics.median(a - b for a, b in zip(rtt, server)):.6f} faces={n}")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(f"usage: {sys.argv[0]} ADDR DOMAIN_ID BOUNDARY REPEATS")
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
