"""Python client of Calor's coupling service (``calor.v1``).

A small layer over the generated stubs: numpy arrays in and out, one
exception class per status code, and a context manager for a domain::

    import numpy as np
    from calor_client import Client

    with Client("127.0.0.1:50051") as calor:
        with calor.create_domain(open("wall.toml").read()) as wall:
            wet = wall.boundaries["wet"]                 # points (n, 3), areas (n,)
            wall.register_interface("wet", wet.points, wet.areas)
            r = wall.step(0.1, flux={"wet": np.full(len(wet.areas), 2e4)})
            print(r.temperatures["wet"].max(), r.energy.step_error)

Units are SI (m, s, K, W/m²). Arrays of points are (n, 3). Options are
keyword-only. Errors are typed by status code and carry the service's
google.rpc details: ``reason`` (``calor.v1.ErrorReason`` without its prefix,
e.g. ``"SOLVER_DIVERGED"``), ``field`` (the refused request field),
``metadata`` (the diagnosis: residual, limit, flag) and ``resource``.
"""

from __future__ import annotations

import dataclasses
import struct
import time
import uuid
from typing import Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import grpc
import numpy as np
from google.rpc import error_details_pb2, status_pb2

from ._proto import calor_pb2 as pb
from ._proto import calor_pb2_grpc as pb_grpc

try:  # Optional: the caller's trace context travels with each call (pip install calor-client[tracing]).
    from opentelemetry.propagate import inject as _inject
except ImportError:  # pragma: no cover - exercised where opentelemetry-api is absent
    _inject = None

__all__ = [
    "Client",
    "Domain",
    "Acceleration",
    "Exchange",
    "Convergence",
    "CalorError",
    "InvalidArgument",
    "NotFound",
    "FailedPrecondition",
    "ResourceExhausted",
    "OutOfRange",
    "Unauthenticated",
    "Unavailable",
    "DeadlineExceeded",
    "Cancelled",
    "Aborted",
    "InternalError",
    "SolverDiverged",
    "pb",
]


class CalorError(Exception):
    """A call the service refused or failed; ``code`` is the gRPC status code.

    ``reason``: the ErrorInfo reason (``"INVALID_ARGUMENT"``, ``"SOLVER_DIVERGED"``, ...);
    ``metadata``: its diagnosis (strings; e.g. ``residual``, ``limit``, ``flag``);
    ``field``: the request field a BadRequest names; ``resource``: (type, name) of an unknown id;
    ``attempts``: for a step, how often it was sent (1 + retries).
    """

    code: grpc.StatusCode = grpc.StatusCode.UNKNOWN
    attempts: int = 1

    def __init__(self, message: str, code: Optional[grpc.StatusCode] = None, reason: str = "",
                 metadata: Optional[Dict[str, str]] = None, field: str = "",
                 resource: Optional[Tuple[str, str]] = None):
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code
        self.reason = reason
        self.metadata: Dict[str, str] = dict(metadata or {})
        self.field = field
        self.resource = resource


class InvalidArgument(CalorError, ValueError):
    """Bad input: the message names the field (e.g. ``loads[0].flux.q[3]``)."""

    code = grpc.StatusCode.INVALID_ARGUMENT


class NotFound(CalorError, KeyError):
    """Unknown domain, interface or snapshot."""

    code = grpc.StatusCode.NOT_FOUND

    def __str__(self) -> str:  # KeyError would quote the message
        return self.message


class FailedPrecondition(CalorError):
    """A call out of order (a plain step while a tentative one is pending, ...)."""

    code = grpc.StatusCode.FAILED_PRECONDITION


class ResourceExhausted(CalorError):
    """A limit of the daemon (particles, memory, domains, message size)."""

    code = grpc.StatusCode.RESOURCE_EXHAUSTED


class OutOfRange(CalorError):
    """A message over the daemon's ``--max-message`` (split the work, or raise the limit)."""

    code = grpc.StatusCode.OUT_OF_RANGE


class Unauthenticated(CalorError):
    """Missing or wrong bearer token."""

    code = grpc.StatusCode.UNAUTHENTICATED


class Unavailable(CalorError):
    """The daemon is unreachable or shutting down."""

    code = grpc.StatusCode.UNAVAILABLE


class DeadlineExceeded(CalorError, TimeoutError):
    """The call's deadline passed (a step is then rolled back by the daemon)."""

    code = grpc.StatusCode.DEADLINE_EXCEEDED


class Cancelled(CalorError):
    """The call was cancelled."""

    code = grpc.StatusCode.CANCELLED


class Aborted(CalorError):
    """A step sent with ``expected_time`` found the committed state elsewhere
    (``metadata``: expected_time, committed_time): nothing was applied."""

    code = grpc.StatusCode.ABORTED


class InternalError(CalorError):
    """A failure of the daemon itself (file I/O, a worker)."""

    code = grpc.StatusCode.INTERNAL


class SolverDiverged(FailedPrecondition):
    """The implicit solve did not converge (``metadata``: iterations, residual,
    tolerance, time); the domain is left at its last committed state."""


_BY_CODE = {c.code: c for c in (InvalidArgument, NotFound, FailedPrecondition, ResourceExhausted, OutOfRange,
                                Unauthenticated, Unavailable, DeadlineExceeded, Cancelled, Aborted, InternalError)}
_BY_REASON = {"SOLVER_DIVERGED": SolverDiverged}


def _details(e: grpc.RpcError) -> dict:
    """The google.rpc details of a status (trailer ``grpc-status-details-bin``)."""
    out = {}
    md = e.trailing_metadata() if hasattr(e, "trailing_metadata") else None
    for key, value in md or ():
        if key != "grpc-status-details-bin":
            continue
        status = status_pb2.Status.FromString(value)
        for any_ in status.details:
            info, bad, res = error_details_pb2.ErrorInfo(), error_details_pb2.BadRequest(), error_details_pb2.ResourceInfo()
            if any_.Unpack(info):
                out["reason"], out["metadata"] = info.reason, dict(info.metadata)
            elif any_.Unpack(bad) and bad.field_violations:
                out["field"] = bad.field_violations[0].field
            elif any_.Unpack(res):
                out["resource"] = (res.resource_type, res.resource_name)
    return out


def _raise(e: grpc.RpcError):
    code = e.code() if hasattr(e, "code") else grpc.StatusCode.UNKNOWN
    d = _details(e)
    cls = _BY_REASON.get(d.get("reason", ""), _BY_CODE.get(code, CalorError))
    raise cls(e.details() if hasattr(e, "details") else str(e), code, **d) from None


def _call(fn, *args, **kw):
    try:
        return fn(*args, **kw)
    except grpc.RpcError as e:
        _raise(e)


_BACKENDS = {None: pb.BACKEND_UNSPECIFIED, "cpu": pb.BACKEND_CPU, "gpu": pb.BACKEND_GPU, "auto": pb.BACKEND_AUTO}
_PRECISIONS = {None: pb.PRECISION_UNSPECIFIED, "f32": pb.PRECISION_F32, "f64": pb.PRECISION_F64}
_BACKEND_NAMES = {v: k for k, v in _BACKENDS.items() if k}
_PRECISION_NAMES = {v: k for k, v in _PRECISIONS.items() if k}


def _enum(table, value, name):
    try:
        return table[value]
    except KeyError:
        raise InvalidArgument(f"{name}: {value!r} is not one of {sorted(k for k in table if k)}") from None


def _points(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.size == 0:
        a = a.reshape(0, 3)  # a part that holds no face
    if a.ndim != 2 or a.shape[1] != 3:
        raise InvalidArgument(f"{name}: expected an (n, 3) array, got shape {a.shape}")
    return a


def _vector(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 1:
        raise InvalidArgument(f"{name}: expected a 1-D array, got shape {a.shape}")
    return a


@dataclasses.dataclass
class Boundary:
    """A coupled boundary as Calor discretises it."""

    name: str
    points: np.ndarray  #: (n, 3) element surface points [m]
    normals: np.ndarray  #: (n, 3) outward unit normals
    areas: np.ndarray  #: (n,) element areas [m²]


_METHODS = {"constant": pb.Acceleration.METHOD_CONSTANT, "aitken": pb.Acceleration.METHOD_AITKEN,
            "iqn-ils": pb.Acceleration.METHOD_IQN_ILS}


@dataclasses.dataclass
class Acceleration:
    """How the daemon answers an interface's iterations within a coupling step
    (tentative steps of one dt): with x the walls answered before and x̃ those
    the solid computed from the loads sent, the residual is r = x̃ − x; the
    answer is x̃ once converged, else the method's next iterate
    (docs/coupling.md, "Acceleration"). At least one tolerance is > 0."""

    method: str = "iqn-ils"  #: "constant", "aitken" or "iqn-ils"
    relaxation: float = 0.5  #: ω of constant relaxation, and of Aitken's and IQN-ILS's first iteration, in (0, 1] [-]
    max_residual: float = 0.0  #: converged when max |r| ≤ this; 0: not used [K]
    relative_residual: float = 0.0  #: converged when |r|₂/|x̃|₂ ≤ this; 0: not used [-]
    reuse_steps: int = 8  #: IQN-ILS: earlier coupling steps reused, 0–100 [-]
    filter: float = 1e-2  #: IQN-ILS: QR2 filter threshold, in (0, 1) [-]
    max_columns: int = 100  #: IQN-ILS: most columns, 1–1000 [-]

    def _pb(self) -> pb.Acceleration:
        if self.method not in _METHODS:
            raise InvalidArgument("acceleration.method: %r is not one of %s" % (self.method, ", ".join(_METHODS)),
                                  field="acceleration.method")
        return pb.Acceleration(method=_METHODS[self.method], relaxation=float(self.relaxation),
                               max_residual=float(self.max_residual), relative_residual=float(self.relative_residual),
                               reuse_steps=int(self.reuse_steps), filter=float(self.filter),
                               max_columns=int(self.max_columns))


@dataclasses.dataclass
class Exchange:
    """The daemon's exchange on an interface (docs/coupling.md, "The exchange
    chosen by the daemon"): the fluxes sent, computed from the walls the
    flow code was answered, are answered with the optimal Robin coefficient
    α = h_f, the flow's conductance −∂q/∂x that the daemon measures from the
    coupling steps' iterations: relaxed walls within a coupling step, the
    Robin load itself in a plain step."""

    #: the flow's conductance before one is measured, e.g. the near-wall
    #: cells' k/δ; None: the flux as sent until then; > 0 [W/(m² K)]
    fluid_h: Optional[float] = None

    def _pb(self) -> pb.Exchange:
        return pb.Exchange(fluid_h=float(self.fluid_h)) if self.fluid_h is not None else pb.Exchange()


@dataclasses.dataclass
class Convergence:
    """Where an accelerated interface's iteration stands after a step."""

    residual: float  #: max |x̃ − x| over the faces [K]
    relative_residual: float  #: |x̃ − x|₂ / |x̃|₂ [-]
    converged: bool  #: the registered tolerances hold (the walls answered are then the solid's own)
    iteration: int  #: this answer's iteration in its coupling step, from 1


@dataclasses.dataclass
class StepResult:
    """What a coupling step answers."""

    time: float  #: simulated time after the step [s]
    substeps: int  #: integrator steps taken
    temperatures: Dict[str, np.ndarray]  #: wall temperature per face, per interface [K]
    energy: pb.EnergyBalance  #: heat_in, interface_heat, radiative_heat, energy_change [J]; step_error, total_error [-]
    tentative: bool
    cg_iterations: int
    compute_seconds: float  #: daemon wall time of setting the loads and advancing [s]
    server_seconds: float  #: daemon wall time of the whole step; the rest of a round trip is transport [s]
    readback_bytes: int  #: device→host bytes of the step (0 on the CPU backend) [bytes]
    replayed: bool = False  #: the daemon's remembered answer to this request id (a retry); nothing applied again
    committed_time: float = 0.0  #: time of the committed state after the step (a tentative one: before it) [s]
    committed_steps: int = 0  #: integrator steps since t = 0 of that committed state
    attempts: int = 1  #: times the step was sent (1 + retries)
    #: with ``response=True``: per interface loaded in the step, each face's
    #: solid conductance for this step, h_s = δq/δT_w [W/(m² K)] (∞: a face
    #: the solid does not see)
    h_solid: Dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    #: per accelerated interface, where its iteration stands (its
    #: ``temperatures`` are the walls to use next)
    convergence: Dict[str, Convergence] = dataclasses.field(default_factory=dict)
    #: every accelerated interface of the step has converged (False when none is)
    converged: bool = False
    #: per interface with the daemon's exchange whose fluxes the step sent,
    #: each face's Robin coefficient α [W/(m² K)] (0: the flux as sent)
    exchange_h: Dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


class Domain:
    """A domain held by the daemon. As a context manager it is deleted on exit
    (unless ``keep=True`` was given to :meth:`Client.create_domain`)."""

    def __init__(self, client: "Client", created, keep: bool = False):
        self._c = client
        self.id: str = created.domain.domain_id
        #: The domain's figures (``calor.v1.Domain``) as last answered.
        self.info: pb.Domain = created.domain
        self.keep = keep
        self.boundaries: Dict[str, Boundary] = {
            b.name: Boundary(
                b.name,
                np.array(b.points, dtype=np.float64).reshape(-1, 3),
                np.array(b.normals, dtype=np.float64).reshape(-1, 3),
                np.array(b.areas, dtype=np.float64),
            )
            for b in getattr(created, "boundaries", ())
        }
        #: Whether the boundary arrays came by ReadBoundary (too large for the creation answer).
        self.surfaces_streamed: bool = getattr(created, "surfaces_omitted", False)
        if self.surfaces_streamed:
            # Too large for the creation answer: streamed in chunks.
            for b in created.boundaries:
                self.boundaries[b.name] = self._read_boundary(b.name, b.elements)
        self.interfaces: Dict[str, int] = {}
        #: (index, count) of the part this handle speaks for (:meth:`set_part`), or None.
        self.part: Optional[Tuple[int, int]] = None
        self._steps_from = (self.info.committed_time, 0)

    def set_part(self, index: int, count: int) -> None:
        """Makes this handle speak for part ``index`` of a participant of ``count``
        parts (one rank of an MPI-parallel flow code: its rank and size; see
        docs/coupling.md, "Partitioned interfaces"). Each part opens its own
        handle (:meth:`Client.domain` with the id rank 0 created) on its own
        connection. From then on :meth:`register_interface` registers this
        part's faces (none is valid) and returns once every part has; :meth:`step`
        sends and receives this part's faces, and the daemon steps once every
        part has sent the step (the parts step in lockstep: the default request
        id is made of the committed time and this handle's step count, alike on
        every part); :meth:`commit` and :meth:`rollback` are collective the same
        way. A part that does not arrive in time fails the call for every part
        (:class:`Aborted`, reason ``PARTS_MISSING``). ``count=1``: whole again."""
        if not (1 <= count <= 4096 and 0 <= index < count):
            raise InvalidArgument(f"part: index {index} of count {count} is not 0 <= index < count <= 4096",
                                  field="part")
        self.part = (index, count) if count > 1 else None

    def _part(self):
        return pb.Part(index=self.part[0], count=self.part[1]) if self.part else None

    def _read_boundary(self, name: str, n: Optional[int] = None) -> Boundary:
        pts = nrm = area = None
        for ch in self._c._stream("ReadBoundary", pb.ReadBoundaryRequest(domain_id=self.id, boundary=name)):
            if pts is None:
                n = ch.total if n is None else n
                pts, nrm, area = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
            k = len(ch.areas)
            pts[ch.offset:ch.offset + k] = np.reshape(ch.points, (k, 3))
            nrm[ch.offset:ch.offset + k] = np.reshape(ch.normals, (k, 3))
            area[ch.offset:ch.offset + k] = ch.areas
        if pts is None:
            pts, nrm, area = np.empty((0, 3)), np.empty((0, 3)), np.empty(0)
        return Boundary(name, pts, nrm, area)

    def __enter__(self) -> "Domain":
        return self

    def __exit__(self, *exc):
        if not self.keep:
            try:
                self.delete()
            except CalorError:
                pass

    @property
    def backend(self) -> str:
        """The backend in use: "cpu" or "gpu"."""
        return _BACKEND_NAMES[self.info.backend]

    @property
    def precision(self) -> str:
        """The precision in use: "f32" or "f64"."""
        return _PRECISION_NAMES[self.info.precision]

    def register_interface(self, boundary: str, centres, areas, *, tolerance: Optional[float] = None,
                           allow_unmatched: bool = False,
                           acceleration: Optional[Acceleration] = None,
                           exchange: Optional[Exchange] = None) -> pb.InterfaceQuality:
        """Registers the flow code's faces (centres (n, 3) [m], areas (n,) [m²]) on a coupled boundary.
        With ``acceleration``, the daemon accelerates the coupling steps' iterations on it: each
        tentative step answers the walls to use next, with ``convergence`` and ``converged``.
        With ``exchange``, the daemon answers its fluxes with the optimal Robin coefficient."""
        c = _points(centres, "centres")
        a = _vector(areas, "areas")
        acc = acceleration._pb() if acceleration is not None else None
        ex = exchange._pb() if exchange is not None else None
        q = self._c._rpc("RegisterInterface", pb.RegisterInterfaceRequest(
            domain_id=self.id, boundary=boundary, centres=c.ravel().tolist(), areas=a.tolist(),
            tolerance=float(tolerance or 0.0), allow_unmatched=allow_unmatched, part=self._part(),
            acceleration=acc, exchange=ex)).quality
        self.interfaces[boundary] = len(a)
        return q

    def step(self, dt: float, *, flux: Optional[Mapping[str, Sequence[float]]] = None,
             robin: Optional[Mapping[str, Tuple[Sequence[float], Sequence[float]]]] = None,
             mixed: Optional[Mapping[str, Tuple[Sequence[float], Sequence[float], Sequence[float]]]] = None,
             radiative_flux: Optional[Mapping[str, Tuple[Sequence[float], Sequence[float], Sequence[float],
                                                         Sequence[float]]]] = None,
             irradiation: Optional[Mapping[str, Tuple[Sequence[float], Sequence[float], Sequence[float],
                                                      Sequence[float]]]] = None,
             keep: Sequence[str] = (), tentative: bool = False, timeout: Optional[float] = None,
             request_id: Optional[str] = None, expected_time: Optional[float] = None,
             response: bool = False, solid_dt: Optional[float] = None) -> StepResult:
        """One coupling step of ``dt`` [s]: per interface, ``flux={name: q [W/m²]}``,
        ``robin={name: (h [W/(m² K)], t_ref [K])}``, or ``mixed={name: (q, h, t_ref)}``
        (q + h (t_ref − T_wall) per face: a face chooses with h = 0 or q = 0);
        with radiation, ``radiative_flux={name: (q, h, t_ref, q_radiative)}``
        (``mixed`` plus the net radiative flux [W/m²] your radiation model
        computed) or ``irradiation={name: (q, h, t_ref, G)}`` (``mixed`` plus
        the incident radiation G [W/m²], which a wall whose scene gives it an
        ``emissivity`` absorbs and emits against in the solid's own step;
        ``energy.radiative_heat`` [J] reports the radiative heat; docs/coupling.md,
        "Radiation at a coupled wall"); ``keep=[name, ...]`` sends no new load for those interfaces (they keep
        the loads they had, as an interface not listed does).

        Retries are safe and automatic: every step carries a ``request_id``
        (a new random one unless given) and, on UNAVAILABLE or
        DEADLINE_EXCEEDED, is sent again with the same id, up to the client's
        ``retries`` times; the daemon applies a plain step once and answers a
        retry from memory (``replayed``). Retries also carry the committed
        time the first attempt started from (``expected_time``), so a step
        that a restarted daemon no longer remembers is refused
        (:class:`Aborted`) rather than applied twice. ``expected_time`` given
        here is sent on every attempt.

        ``response=True`` also answers each loaded interface's solid
        conductance per face for this step (``h_solid``), at the cost of one
        more step of ``dt`` per such interface (docs/coupling.md, "The
        solid's response").

        ``solid_dt`` [s] (≥ dt) sub-cycles the solid: a plain step with it
        adds its fluxes (every interface sends ``flux``) to the daemon's open
        window, and the solid advances by the window's length with its mean
        fluxes once that reaches ``solid_dt``; in between the walls answered
        are interpolated linearly in time, and ``energy.window_heat`` [J] is
        the heat sent that the solid has not taken yet (docs/coupling.md,
        "Solid steps longer than the flow's")."""
        loads = []
        for name, q in (flux or {}).items():
            loads.append(pb.InterfaceLoad(interface=name, flux=pb.FluxValues(q=_vector(q, f"flux[{name}]").tolist())))
        for name, (h, t) in (robin or {}).items():
            loads.append(pb.InterfaceLoad(interface=name, robin=pb.RobinValues(
                h=_vector(h, f"robin[{name}].h").tolist(), t_ref=_vector(t, f"robin[{name}].t_ref").tolist())))
        for name, (q, h, t) in (mixed or {}).items():
            loads.append(pb.InterfaceLoad(interface=name, mixed=pb.MixedValues(
                q=_vector(q, f"mixed[{name}].q").tolist(), h=_vector(h, f"mixed[{name}].h").tolist(),
                t_ref=_vector(t, f"mixed[{name}].t_ref").tolist())))
        for name, (q, h, t, r) in (radiative_flux or {}).items():
            f = f"radiative_flux[{name}]"
            loads.append(pb.InterfaceLoad(interface=name, radiative_flux=pb.RadiativeFluxValues(
                q=_vector(q, f + ".q").tolist(), h=_vector(h, f + ".h").tolist(),
                t_ref=_vector(t, f + ".t_ref").tolist(), q_radiative=_vector(r, f + ".q_radiative").tolist())))
        for name, (q, h, t, g) in (irradiation or {}).items():
            f = f"irradiation[{name}]"
            loads.append(pb.InterfaceLoad(interface=name, irradiation=pb.IrradiationValues(
                q=_vector(q, f + ".q").tolist(), h=_vector(h, f + ".h").tolist(),
                t_ref=_vector(t, f + ".t_ref").tolist(), irradiation=_vector(g, f + ".irradiation").tolist())))
        for name in keep:
            loads.append(pb.InterfaceLoad(interface=name, keep=pb.KeepValues()))
        start_from = self.info.committed_time
        if self.part and not request_id:
            # Every part names the step alike (see set_part).
            at, n = self._steps_from
            n = n if at == start_from else 0
            self._steps_from = (start_from, n + 1)
            request_id = "parts-%016x-%d" % (struct.unpack("<Q", struct.pack("<d", start_from))[0], n)
        req = pb.StepRequest(domain_id=self.id, dt=float(dt), tentative=tentative, loads=loads,
                             request_id=request_id or uuid.uuid4().hex, part=self._part(), response=response)
        if solid_dt is not None:
            req.solid_dt = float(solid_dt)
        if expected_time is not None:
            req.expected_time = float(expected_time)
        elif self.part:
            # Every attempt of every part states where the step starts.
            req.expected_time = start_from
        attempt = 0
        while True:
            try:
                r = self._c._rpc("Step", req, timeout=timeout)
                break
            except CalorError as e:
                if not isinstance(e, (Unavailable, DeadlineExceeded)) or attempt >= self._c.retries:
                    e.attempts = attempt + 1
                    raise
                attempt += 1
                if expected_time is None:
                    req.expected_time = start_from
                time.sleep(self._c.retry_wait * attempt)
        self.info.committed_time = r.committed_time
        return StepResult(r.time, r.substeps, {t.interface: np.array(t.t_wall) for t in r.temperatures}, r.energy,
                          r.tentative, r.cg_iterations, r.compute_seconds, r.server_seconds, r.readback_bytes,
                          r.replayed, r.committed_time, r.committed_steps, attempt + 1,
                          {t.interface: np.array(t.h_solid) for t in r.temperatures if t.h_solid},
                          {t.interface: Convergence(t.residual, t.relative_residual, t.converged, t.iteration)
                           for t in r.temperatures if t.iteration}, r.converged,
                          {t.interface: np.array(t.exchange_h) for t in r.temperatures if t.exchange_h})

    def response(self, dt: float, interfaces: Sequence[str] = ()) -> Dict[str, np.ndarray]:
        """Interface name → each face's solid conductance h_s [W/(m² K)] for a
        step of ``dt`` [s] from the committed state under the loads the
        interfaces hold now, with nothing applied (docs/coupling.md, "The
        solid's response"; it costs 1 + n steps of dt); ``interfaces`` empty:
        every registered one."""
        r = self._c._rpc("ReadWallTemperatures", pb.ReadWallTemperaturesRequest(
            domain_id=self.id, interfaces=list(interfaces), part=self._part(), response_dt=float(dt)))
        return {t.interface: np.array(t.h_solid) for t in r.temperatures}

    def wall_temperatures(self, interfaces: Sequence[str] = ()) -> Dict[str, np.ndarray]:
        """Interface name → its faces' current wall temperatures [K], with
        nothing advanced (those the last step answered, a pending tentative
        step's while one is pending); ``interfaces`` empty: every registered one."""
        r = self._c._rpc("ReadWallTemperatures", pb.ReadWallTemperaturesRequest(
            domain_id=self.id, interfaces=list(interfaces), part=self._part()))
        return {t.interface: np.array(t.t_wall) for t in r.temperatures}

    def commit(self) -> pb.Domain:
        """Accepts the pending tentative step (collective for a part; repeated
        right after an applied commit, it answers as that one did)."""
        self.info = self._c._rpc("Commit", pb.CommitRequest(domain_id=self.id, part=self._part())).domain
        return self.info

    def rollback(self) -> pb.Domain:
        """Back to the last committed state."""
        self.info = self._c._rpc("Rollback", pb.RollbackRequest(domain_id=self.id, part=self._part())).domain
        return self.info

    def _read(self, field, chunk_values: int = 0) -> np.ndarray:
        out = None
        for ch in self._c._stream("ReadField", pb.ReadFieldRequest(domain_id=self.id, field=field,
                                                                   chunk_values=chunk_values)):
            if out is None:
                out = np.empty(ch.total, dtype=np.float64)
            out[ch.offset:ch.offset + len(ch.values)] = ch.values
        return out if out is not None else np.empty(0)

    def temperature(self) -> np.ndarray:
        """The temperature field [K], one per particle (streamed in chunks)."""
        return self._read(pb.FIELD_TEMPERATURE)

    def positions(self) -> np.ndarray:
        """Particle positions (n, 3) [m]."""
        return self._read(pb.FIELD_POSITION).reshape(-1, 3)

    def set_temperature(self, t, *, chunk_values: int = 1 << 20) -> int:
        """Replaces the temperature field [K] (all or nothing)."""
        t = _vector(t, "temperature")

        def chunks():
            for off in range(0, max(len(t), 1), chunk_values):
                yield pb.WriteFieldRequest(domain_id=self.id, field=pb.FIELD_TEMPERATURE, offset=off, total=len(t),
                                    values=t[off:off + chunk_values].tolist())

        return self._c._rpc("WriteField", chunks()).values

    def probes(self) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
        """Probe name → (points (n, 3) [m], temperatures (n,) [K])."""
        r = self._c._rpc("ReadProbes", pb.ReadProbesRequest(domain_id=self.id))
        return {p.name: (np.array(p.points).reshape(-1, 3), np.array(p.values)) for p in r.probes}

    def snapshot(self, *, name: str = "") -> pb.SnapshotDomainResponse:
        """Writes a snapshot into the daemon's state folder."""
        return self._c._rpc("SnapshotDomain", pb.SnapshotDomainRequest(domain_id=self.id, name=name))

    def refresh(self) -> pb.Domain:
        """Re-reads the domain's figures."""
        self.info = self._c._rpc("GetDomain", pb.GetDomainRequest(domain_id=self.id)).domain
        return self.info

    def delete(self) -> int:
        """Deletes the domain on the daemon; answers the bytes freed."""
        return self._c._rpc("DeleteDomain", pb.DeleteDomainRequest(domain_id=self.id)).freed_bytes


class Client:
    """A connection to ``calor serve``.

    ``token``: the bearer token (``--token-file`` of the daemon);
    ``root_certificates``: PEM bytes of the CA for a TLS daemon;
    ``timeout``: default deadline of every call [s] (None: none);
    ``retries``: how often a step is sent again, with the same request id,
    after UNAVAILABLE or DEADLINE_EXCEEDED (see :meth:`Domain.step`);
    ``retry_wait``: the wait before the k-th retry is k times this [s].
    """

    def __init__(self, address: str = "127.0.0.1:50051", *, token: Optional[str] = None,
                 root_certificates: Optional[bytes] = None, timeout: Optional[float] = None,
                 max_message: int = 64 << 20, retries: int = 3, retry_wait: float = 0.2):
        opts = [("grpc.max_receive_message_length", max_message), ("grpc.max_send_message_length", max_message)]
        if root_certificates is not None:
            self._channel = grpc.secure_channel(address, grpc.ssl_channel_credentials(root_certificates), opts)
        else:
            self._channel = grpc.insecure_channel(address, opts)
        self._stub = pb_grpc.CalorServiceStub(self._channel)
        self._metadata = [("authorization", f"Bearer {token}")] if token else []
        self.timeout = timeout
        self.retries = int(retries)
        self.retry_wait = float(retry_wait)

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._channel.close()

    def _call_metadata(self):
        """The token and the caller's trace context (W3C ``traceparent`` and
        ``tracestate``): the current OpenTelemetry span's, when the
        ``opentelemetry-api`` package is installed and a span is recording,
        so that the daemon's spans join the caller's trace."""
        if _inject is None:
            return self._metadata
        carrier: Dict[str, str] = {}
        _inject(carrier)
        return self._metadata + [(k, v) for k, v in carrier.items() if k in ("traceparent", "tracestate")]

    def _rpc(self, name, request, timeout: Optional[float] = None):
        return _call(getattr(self._stub, name), request, metadata=self._call_metadata(),
                     timeout=timeout if timeout is not None else self.timeout)

    def _stream(self, name, request) -> Iterable:
        try:
            yield from getattr(self._stub, name)(request, metadata=self._call_metadata(), timeout=self.timeout)
        except grpc.RpcError as e:
            _raise(e)

    def create_domain(self, scene_toml: str, *, backend: Optional[str] = None, precision: Optional[str] = None,
                      keep: bool = False) -> Domain:
        """Builds a domain from a scene's TOML text; ``backend`` "cpu" | "gpu" | "auto", ``precision`` "f32" | "f64"."""
        r = self._rpc("CreateDomain", pb.CreateDomainRequest(
            scene_toml=scene_toml, backend=_enum(_BACKENDS, backend, "backend"),
            precision=_enum(_PRECISIONS, precision, "precision")))
        return Domain(self, r, keep)

    def domain(self, domain_id: str, *, boundaries: Sequence[str] = ()) -> Domain:
        """A handle on a domain the daemon already holds: after a reconnect, or
        after the daemon restarted from its ``--state-dir`` (ids are kept).
        The coupled ``boundaries`` named are read (ReadBoundary); the handle is
        never deleted on exit."""
        r = self._rpc("GetDomain", pb.GetDomainRequest(domain_id=domain_id))
        d = Domain(self, r, keep=True)
        for name in boundaries:
            d.boundaries[name] = d._read_boundary(name)
        return d

    def restore_domain(self, name: str, *, backend: Optional[str] = None, precision: Optional[str] = None,
                       keep: bool = False) -> Domain:
        """A new domain from a snapshot in the daemon's state folder."""
        r = self._rpc("RestoreDomain", pb.RestoreDomainRequest(
            name=name, backend=_enum(_BACKENDS, backend, "backend"), precision=_enum(_PRECISIONS, precision, "precision")))
        return Domain(self, r, keep)

    def domains(self, *, page_size: int = 0) -> list:
        """Every domain held (``calor.v1.Domain`` messages, by id), read a page at a time."""
        out, token = [], ""
        while True:
            r = self._rpc("ListDomains", pb.ListDomainsRequest(page_size=page_size, page_token=token))
            out.extend(r.domains)
            token = r.next_page_token
            if not token:
                return out

    def start_batch(self, scene_toml: str, name: str, *, backend: Optional[str] = None,
                    precision: Optional[str] = None) -> pb.BatchRun:
        """Starts a batch run of a scene (with a [run] table) on the daemon and
        answers it at once. The run belongs to the daemon: it goes on when this
        client goes, and ends when it finishes or :meth:`cancel_batch` stops it."""
        return self._rpc("StartBatchRun", pb.StartBatchRunRequest(
            scene_toml=scene_toml, name=name, backend=_enum(_BACKENDS, backend, "backend"),
            precision=_enum(_PRECISIONS, precision, "precision"))).run

    def batch(self, name: str) -> pb.BatchRun:
        """A batch run's state, progress and result."""
        return self._rpc("GetBatchRun", pb.GetBatchRunRequest(name=name)).run

    def watch_batch(self, name: str) -> Iterable[pb.BatchRun]:
        """The batch run as it progresses; the last one is its final state."""
        for m in self._stream("WatchBatchRun", pb.WatchBatchRunRequest(name=name)):
            yield m.run

    def cancel_batch(self, name: str) -> pb.BatchRun:
        """Asks a batch run to stop at its next step."""
        return self._rpc("CancelBatchRun", pb.CancelBatchRunRequest(name=name)).run

    def run_batch(self, scene_toml: str, name: str, *, backend: Optional[str] = None, precision: Optional[str] = None,
                  progress: Optional[Callable[[pb.BatchProgress], Optional[bool]]] = None) -> str:
        """Starts a batch run and waits for its end; ``progress(report)`` is
        called for each report and may return False to cancel the run.
        Answers the result file's path on the server; a failed or cancelled
        run raises its error."""
        self.start_batch(scene_toml, name, backend=backend, precision=precision)
        cancelled = False
        run = None
        for run in self.watch_batch(name):
            if run.state == pb.BATCH_RUN_STATE_RUNNING and progress is not None and not cancelled:
                if progress(run.progress) is False:
                    self.cancel_batch(name)
                    cancelled = True
        if run is None:
            raise CalorError(f"batch `{name}`: the watch ended without a state")
        if run.state == pb.BATCH_RUN_STATE_SUCCEEDED:
            return run.result_path
        if run.state == pb.BATCH_RUN_STATE_CANCELLED:
            raise Cancelled(f"batch `{name}` cancelled at t = {run.progress.time} s: {run.error_message}")
        code = {c.value[0]: c for c in grpc.StatusCode}.get(run.error_code, grpc.StatusCode.UNKNOWN)
        raise _BY_CODE.get(code, CalorError)(f"batch `{name}` failed: {run.error_message}", code)
