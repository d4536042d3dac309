"""A trace started in the Python client holds the daemon's spans.

Run by tests/operations.rs: this script serves an OTLP trace receiver (the
OpenTelemetry collector protocol, from the ``opentelemetry-proto`` package)
on loopback and prints ``otlp HOST:PORT``; the test starts ``calor serve
--otlp http://HOST:PORT`` and writes its address on this script's stdin.
The script then steps a domain inside a span of its own (``opentelemetry-sdk``)
and waits until the receiver holds, in that span's trace, the daemon's
``calor.v1.CalorService/Step`` span as the client span's child, and the step's
``wait``, ``solve`` and ``advance`` spans below it. Exit status 0 when all are
there.

``trace_join.py --receiver`` only serves the receiver (prints ``otlp
HOST:PORT``) until its stdin closes, then prints the spans received: the
collector of ``calor bench --coupling --otlp`` (docs/operations.md)."""

import os
import sys
import threading
import time
from concurrent import futures

import grpc
import numpy as np
from opentelemetry.proto.collector.trace.v1 import trace_service_pb2, trace_service_pb2_grpc
from opentelemetry.sdk.trace import TracerProvider

from calor_client import Client

# The client tests' slab: 16 coupled faces on `wet`.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_client import SCENE  # noqa: E402


class Receiver(trace_service_pb2_grpc.TraceServiceServicer):
    """Keeps every span exported to it, with its service name."""

    def __init__(self):
        self.spans = []
        self.lock = threading.Lock()

    def Export(self, request, context):
        with self.lock:
            for rs in request.resource_spans:
                service = next((a.value.string_value for a in rs.resource.attributes if a.key == "service.name"), "")
                for ss in rs.scope_spans:
                    for s in ss.spans:
                        self.spans.append((service, s))
        return trace_service_pb2.ExportTraceServiceResponse()


def main():
    receiver = Receiver()
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
    trace_service_pb2_grpc.add_TraceServiceServicer_to_server(receiver, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    print(f"otlp 127.0.0.1:{port}", flush=True)
    if sys.argv[1:] == ["--receiver"]:
        sys.stdin.read()
        print(f"{len(receiver.spans)} spans received")
        return 0
    address = sys.stdin.readline().strip()

    provider = TracerProvider()
    tracer = provider.get_tracer("flow-code")
    with Client(address, timeout=60) as calor, tracer.start_as_current_span("flow time step") as mine:
        with calor.create_domain(SCENE) as d:
            wet = d.boundaries["wet"]
            d.register_interface("wet", wet.points, wet.areas)
            d.step(1.0, flux={"wet": np.full(len(wet.areas), 1e4)})
    ctx = mine.get_span_context()

    # The daemon exports in batches (every 5 s by default): wait for them.
    deadline = time.monotonic() + 40
    found = {}
    while time.monotonic() < deadline:
        with receiver.lock:
            ours = [(svc, s) for svc, s in receiver.spans if int.from_bytes(s.trace_id, "big") == ctx.trace_id]
        steps = [s for _, s in ours if s.name == "calor.v1.CalorService/Step"
                 and int.from_bytes(s.parent_span_id, "big") == ctx.span_id]
        if steps:
            step = steps[0]
            below = {s.name: s for _, s in ours if s.parent_span_id == step.span_id}
            advance = [s for _, s in ours if s.name == "advance"
                       and "solve" in below and s.parent_span_id == below["solve"].span_id]
            found = {"step": step, "wait": below.get("wait"), "solve": below.get("solve"),
                     "advance": advance[0] if advance else None,
                     "services": sorted({svc for svc, _ in ours})}
            if all(found[k] is not None for k in ("wait", "solve", "advance")):
                break
        time.sleep(0.2)
    server.stop(0)
    if not found or any(found[k] is None for k in ("wait", "solve", "advance")):
        with receiver.lock:
            names = [(svc, s.name, s.trace_id.hex(), s.parent_span_id.hex()) for svc, s in receiver.spans]
        print(f"trace {ctx.trace_id:032x} span {ctx.span_id:016x}: not joined; received {names}: {found}")
        return 1
    if "calor" not in found["services"]:
        print(f"the daemon's spans lack service.name = calor: {found['services']}")
        return 1
    ms = lambda s: (s.end_time_unix_nano - s.start_time_unix_nano) / 1e6
    print(f"joined: trace {ctx.trace_id:032x}: flow time step > calor.v1.CalorService/Step ({ms(found['step']):.2f} ms)"
          f" > wait ({ms(found['wait']):.3f} ms), solve ({ms(found['solve']):.2f} ms) > advance"
          f" ({ms(found['advance']):.2f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
