"""The Python client's side of the shared retry-protocol test
(tests/common/retry.rs): reads one command per line on stdin and answers each
with one JSON line on stdout.

    create PATH          builds a domain from the scene file PATH
    step DT TIMEOUT      one plain step of DT [s], deadline TIMEOUT [s] (0: none)
    time                 the domain's simulated time [s]

The client connects to CALOR_ADDRESS with retries=CALOR_RETRIES and
retry_wait=CALOR_RETRY_WAIT.
"""
import json
import os
import sys
import time

import calor_client

client = calor_client.Client(os.environ["CALOR_ADDRESS"], retries=int(os.environ["CALOR_RETRIES"]),
                             retry_wait=float(os.environ["CALOR_RETRY_WAIT"]))
domain = None
for line in sys.stdin:
    cmd = line.split()
    if not cmd:
        continue
    if cmd[0] == "create":
        with open(cmd[1]) as f:
            domain = client.create_domain(f.read(), keep=True)
        out = {"domain": domain.id, "time_step": domain.info.time_step}
    elif cmd[0] == "step":
        dt, timeout = float(cmd[1]), float(cmd[2])
        start = time.monotonic()
        try:
            r = domain.step(dt, timeout=timeout or None)
            out = {"ok": True, "attempts": r.attempts, "committed_time": r.committed_time, "replayed": r.replayed}
        except calor_client.CalorError as e:
            out = {"ok": False, "code": e.code.name, "attempts": e.attempts, "field": e.field}
        out["elapsed"] = time.monotonic() - start
    elif cmd[0] == "time":
        out = {"time": domain.refresh().time}
    else:
        out = {"error": f"unknown command {cmd[0]}"}
    print(json.dumps(out), flush=True)
