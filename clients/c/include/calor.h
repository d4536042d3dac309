/*
 * calor.h: the C client of Calor's coupling service (calor.v1 over gRPC).
 *
 * A flow code connects to a `calor serve` daemon, creates or restores a solid
 * domain from a scene, registers its wall faces on one of the scene's
 * `coupled` boundaries, and then, every coupling step, sends the heat loads
 * on those faces and receives the wall temperatures. Units are SI: [s], [K],
 * [m], [m^2], [W/m^2], [W/(m^2 K)]. Arrays of 3-vectors are flattened
 * x0, y0, z0, x1, ...
 *
 * Contract
 * - Handles are opaque. A calor_client is one connection; a calor_domain is
 *   one domain held by the daemon, reached through the connection it was made
 *   with (it keeps that connection alive: free them in any order).
 * - Every call returns a calor_status: CALOR_OK (0), or the gRPC status code
 *   of the failure (the same numbers). On a failure the handle the call was
 *   made on records the error: calor_*_error_message (the diagnosis),
 *   calor_*_error_field (the request field at fault, "" if none),
 *   calor_*_error_reason (calor.v1's ErrorReason without its prefix, e.g.
 *   "SOLVER_DIVERGED", "" if none) and calor_*_error_detail (the error's
 *   metadata: "residual", "limit", "committed_time", ...). A call that
 *   succeeds clears it. The strings belong to the handle and stay valid
 *   until its next call or its free.
 * - Errors found before anything is sent (a NULL pointer, a string that is
 *   not UTF-8, a value out of its range) are CALOR_INVALID_ARGUMENT and
 *   name the argument in the field; so is a buffer whose length is not
 *   the daemon's count (nothing is then written into it). A NULL handle is CALOR_INVALID_ARGUMENT
 *   too, with no handle to hold a message. Nothing (a C++ exception, a Rust panic)
 *   crosses this ABI: an internal failure is CALOR_INTERNAL.
 * - Buffers: the caller owns every buffer it passes; the library copies what
 *   it reads and writes only the lengths the call names. Strings returned as
 *   `const char *` belong to the handle (see each function). Objects the
 *   library allocates (calor_client, calor_domain, calor_id_list) are freed
 *   with their own *_free function, which accepts NULL.
 * - Threads: every handle may be used from any thread. Calls on one handle
 *   are serialised by a lock (and share its last error); calls on different
 *   handles, even of one connection, run concurrently. Use one handle per
 *   thread when the errors matter.
 * - Timeouts: every call gets the client's deadline (calor_connect's
 *   timeout_s); when it passes, the call returns CALOR_DEADLINE_EXCEEDED.
 *   A plain step is retried on CALOR_UNAVAILABLE and
 *   CALOR_DEADLINE_EXCEEDED with the same request id and the committed time
 *   it started from, so a retry is never applied twice (see calor_step).
 *
 * Link with -lcalor_client (pkg-config calor, or CMake's Calor::client).
 */
#ifndef CALOR_H
#define CALOR_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The library's version, "MAJOR.MINOR.PATCH". */
#define CALOR_VERSION_MAJOR 0
#define CALOR_VERSION_MINOR 2
#define CALOR_VERSION_PATCH 0

/* The status of a call: the gRPC status codes. */
typedef enum calor_status {
  CALOR_OK = 0,
  CALOR_CANCELLED = 1,
  CALOR_UNKNOWN = 2,
  /* bad input: a length, a NaN, dt <= 0, a scene refused (the field says which) */
  CALOR_INVALID_ARGUMENT = 3,
  /* the call's deadline passed */
  CALOR_DEADLINE_EXCEEDED = 4,
  /* no domain, interface or snapshot of that name */
  CALOR_NOT_FOUND = 5,
  CALOR_ALREADY_EXISTS = 6,
  CALOR_PERMISSION_DENIED = 7,
  /* a limit of the daemon (particles, memory, domains) */
  CALOR_RESOURCE_EXHAUSTED = 8,
  /* a call out of order (a tentative step pending), or a solve that failed:
     the domain is at its last committed state */
  CALOR_FAILED_PRECONDITION = 9,
  /* a step whose expected time is not the committed state's, or a collective
     call of a partitioned participant whose parts did not all arrive:
     nothing applied */
  CALOR_ABORTED = 10,
  /* a message over the daemon's --max-message */
  CALOR_OUT_OF_RANGE = 11,
  CALOR_UNIMPLEMENTED = 12,
  /* a failure of the daemon or of this library */
  CALOR_INTERNAL = 13,
  /* no daemon at the address, or it is shutting down */
  CALOR_UNAVAILABLE = 14,
  CALOR_DATA_LOSS = 15,
  /* missing or wrong token */
  CALOR_UNAUTHENTICATED = 16
} calor_status;

/* Where a domain lives; DEFAULT keeps the scene's numerics.backend. */
typedef enum calor_backend {
  CALOR_BACKEND_DEFAULT = 0,
  CALOR_BACKEND_CPU = 1,
  CALOR_BACKEND_GPU = 2,
  /* a hardware GPU when the daemon has one, else the CPU */
  CALOR_BACKEND_AUTO = 3
} calor_backend;

/* Floating-point width of the state; DEFAULT keeps numerics.precision. */
typedef enum calor_precision {
  CALOR_PRECISION_DEFAULT = 0,
  CALOR_PRECISION_F32 = 1,
  CALOR_PRECISION_F64 = 2
} calor_precision;

typedef struct calor_client calor_client;
typedef struct calor_domain calor_domain;
typedef struct calor_id_list calor_id_list;

/* "0.2.0". Static storage. */
const char *calor_version(void);

/* The status code's name, e.g. "INVALID_ARGUMENT". Static storage. */
const char *calor_status_name(int status);

/* ------------------------------------------------------------------ */
/* Connection                                                          */
/* ------------------------------------------------------------------ */

/*
 * Connects to a daemon and checks that it answers.
 * address:   "host:port", "http://host:port" or "https://host:port".
 * token:     the bearer token (the daemon's --token-file), or NULL / "".
 * ca_file:   a PEM file of the CA that signed a TLS daemon's certificate, or
 *            NULL / "" for a plain connection; given, the connection is TLS.
 * timeout_s: the deadline of every call and of the connection [s]; 0 means
 *            none (a step then waits as long as its solve takes). >= 0.
 * out:       receives the handle. As in sqlite3_open, a handle is returned
 *            even when the connection fails (unless out is NULL): read its
 *            error, then free it with calor_client_free.
 */
calor_status calor_connect(const char *address, const char *token, const char *ca_file, double timeout_s,
                           calor_client **out);

/* Closes the connection once no domain handle uses it. Accepts NULL. */
void calor_client_free(calor_client *client);

/*
 * How often a step (plain or tentative) is sent again after CALOR_UNAVAILABLE or
 * CALOR_DEADLINE_EXCEEDED (retries, 0..100, default 3), and the wait before
 * the k-th retry, k * wait_s (0..60 s, default 0.2 s). Applies to the domain
 * handles made from this client afterwards.
 */
calor_status calor_client_set_retries(calor_client *client, int retries, double wait_s);

/*
 * The caller's trace context, sent with every later call of this client and
 * of its domain handles (W3C Trace Context metadata), so that the daemon's
 * spans (calor serve --otlp) join the flow code's trace.
 * traceparent: "00-<32 hex trace id>-<16 hex parent span id>-<2 hex flags>",
 *              lowercase; NULL or "" stops sending one.
 * tracestate:  the vendor entries to pass along, or NULL / "".
 * Set it again for each span the calls belong to (for instance once per
 * time step).
 */
calor_status calor_client_set_trace_context(calor_client *client, const char *traceparent, const char *tracestate);

/* The last failed call's diagnosis on this handle; "" after a success. */
const char *calor_client_error_message(const calor_client *client);
/* The request field at fault ("" if none), e.g. "scene_toml". */
const char *calor_client_error_field(const calor_client *client);
/* The ErrorReason without its prefix ("" if none), e.g. "INVALID_SCENE". */
const char *calor_client_error_reason(const calor_client *client);
/* One entry of the error's metadata ("limit", "value", ...), or NULL. */
const char *calor_client_error_detail(const calor_client *client, const char *key);

/* ------------------------------------------------------------------ */
/* Domains                                                             */
/* ------------------------------------------------------------------ */

/* A domain's figures (GetDomain). */
typedef struct calor_domain_info {
  uint64_t particles;         /* [-] */
  double stable_dt;           /* forward Euler's bound for the current loads [s] */
  double time_step;           /* the step the integrator takes [s] */
  uint64_t memory_bytes;      /* held by the backend [bytes] */
  uint64_t host_memory_bytes; /* geometry and model on the daemon's host [bytes] */
  int backend;                /* calor_backend: CPU or GPU */
  int precision;              /* calor_precision: F32 or F64 */
  double time;                /* simulated time of the current state [s] */
  uint64_t steps;             /* integrator steps since t = 0 [-] */
  int pending;                /* 1 while a tentative step awaits commit or rollback */
  double committed_time;      /* simulated time of the last committed state [s] */
  uint64_t interfaces;        /* boundaries with a registered interface [-] */
} calor_domain_info;

/*
 * Builds a domain from a scene's TOML text (docs/scene.md); backend and
 * precision override the scene's unless DEFAULT. On success *out is a new
 * handle; on failure *out is NULL and the client holds the error (a scene
 * error names the scene's field, e.g. "materials.steel.k").
 */
calor_status calor_domain_create(calor_client *client, const char *scene_toml, calor_backend backend,
                                 calor_precision precision, calor_domain **out);

/* A handle on a domain the daemon already holds (by id); *out NULL on failure. */
calor_status calor_domain_open(calor_client *client, const char *domain_id, calor_domain **out);

/* Builds a new domain from a snapshot file in the daemon's state folder. */
calor_status calor_domain_restore(calor_client *client, const char *snapshot_name, calor_backend backend,
                                  calor_precision precision, calor_domain **out);

/* The ids of the domains the daemon holds (all pages). *out NULL on failure. */
calor_status calor_list_domains(calor_client *client, calor_id_list **out);
size_t calor_id_list_len(const calor_id_list *list);
/* The i-th id (i < len), or NULL. Owned by the list. */
const char *calor_id_list_get(const calor_id_list *list, size_t i);
void calor_id_list_free(calor_id_list *list);

/* Frees the handle only; the domain stays on the daemon. Accepts NULL. */
void calor_domain_free(calor_domain *domain);

/* Deletes the domain on the daemon (the handle must still be freed).
   freed_bytes may be NULL. */
calor_status calor_domain_delete(calor_domain *domain, uint64_t *freed_bytes);

/* The domain's id. Owned by the handle, valid until calor_domain_free. */
const char *calor_domain_id(const calor_domain *domain);

/* Reads the domain's figures from the daemon. */
calor_status calor_domain_get_info(calor_domain *domain, calor_domain_info *info);

const char *calor_domain_error_message(const calor_domain *domain);
const char *calor_domain_error_field(const calor_domain *domain);
const char *calor_domain_error_reason(const calor_domain *domain);
const char *calor_domain_error_detail(const calor_domain *domain, const char *key);

/* ------------------------------------------------------------------ */
/* Coupled boundaries and interfaces                                   */
/* ------------------------------------------------------------------ */

/*
 * Makes this handle speak for part `index` of a participant of `count` parts
 * (one rank of an MPI-parallel flow code: index = rank, count = size; see
 * docs/coupling.md, "Partitioned interfaces"). Each part opens its own handle
 * on the domain (calor_domain_open with the id rank 0 created) over its own
 * connection. From then on the handle's calls are its part's:
 * - calor_register_interface registers this part's faces (faces may be 0);
 *   it returns once every part has registered, with the whole interface's
 *   quality (and this part's counts in part_faces, part_unmatched);
 * - calor_step sends this part's faces' loads and receives their wall
 *   temperatures; the daemon steps once every part has sent the step. The
 *   parts must step in lockstep: the default request id is made of the
 *   committed time and the handle's step count, alike on every part;
 * - calor_commit and calor_rollback are collective the same way;
 * - calor_read_wall_temperatures reads this part's faces.
 * A part that does not arrive in time (the daemon's --part-wait, or a
 * caller's deadline) fails the call for every part with CALOR_ABORTED,
 * reason "PARTS_MISSING", detail "missing_parts" ("1,3"); nothing is
 * applied. count = 1 makes the handle whole again. index < count <= 4096.
 */
calor_status calor_domain_set_part(calor_domain *domain, uint32_t index, uint32_t count);

/*
 * on = 1: from now on every calor_step of this handle also asks for the
 * solid's response (docs/coupling.md, "The solid's response"): for each
 * face of every interface loaded in the step, the solid's conductance for
 * that step, h_s = dq / dT_w [W/(m^2 K)] for a flux change dq into the
 * solid, uniform over the interface (INFINITY for a face the solid does
 * not see); read it with calor_step_h_solid. Each such step costs one more
 * step of the same dt per loaded interface. on = 0 turns it off. The
 * parts of a partitioned interface must all ask, or none.
 */
calor_status calor_domain_set_response(calor_domain *domain, int on);

/* The last calor_step's solid conductances of `interface`, one per face of
   this handle's part (faces must match), into h_solid [W/(m^2 K)].
   CALOR_FAILED_PRECONDITION when that step did not ask for them or did not
   load `interface`. */
calor_status calor_step_h_solid(calor_domain *domain, const char *interface, double *h_solid, size_t faces);

/* How the daemon iterates an interface's coupling steps (calor_domain_set_acceleration). */
typedef enum calor_acceleration_method {
  CALOR_ACCELERATION_NONE = 0,     /* the solid's walls as they are */
  CALOR_ACCELERATION_CONSTANT = 1, /* x + w r */
  CALOR_ACCELERATION_AITKEN = 2,   /* Aitken's dynamic relaxation */
  CALOR_ACCELERATION_IQN_ILS = 3   /* interface quasi-Newton, least-squares inverse Jacobian */
} calor_acceleration_method;

typedef struct calor_acceleration {
  calor_acceleration_method method;
  /* Relaxation w of constant relaxation, and of the first iteration of
     Aitken and IQN-ILS; 0 selects 0.5; range (0, 1] [-]. */
  double relaxation;
  /* Converged when max |r| over the faces <= this; 0: not used [K]. */
  double max_residual;
  /* Converged when |r|_2 / |x~|_2 <= this; 0: not used [-]. One of the two
     tolerances is > 0; with both, both must hold. */
  double relative_residual;
  /* IQN-ILS: earlier coupling steps reused; < 0 selects 8; range 0-100 [-]. */
  int reuse_steps;
  /* IQN-ILS: QR2 filter threshold; 0 selects 1e-2; range (0, 1) [-]. */
  double filter;
  /* IQN-ILS: most columns; 0 selects 100; range 1-1000 [-]. */
  uint32_t max_columns;
} calor_acceleration;

/*
 * The acceleration the following calor_register_interface calls of this
 * handle ask for (docs/coupling.md, "Acceleration"); NULL or method NONE:
 * none. With it, within a coupling step (tentative steps of one dt from the
 * committed state) each calor_step answers in t_wall the wall temperatures
 * the flow code should use next: with x the walls answered before and x~ the
 * walls the solid computed from the loads sent, r = x~ - x; once converged,
 * x~ itself, the state a commit keeps. Read the residual and the converged
 * flag with calor_step_convergence. The parts of a partitioned interface
 * give the same. Bad settings are refused by calor_register_interface with
 * CALOR_INVALID_ARGUMENT naming "acceleration.<field>".
 */
calor_status calor_domain_set_acceleration(calor_domain *domain, const calor_acceleration *acceleration);

/* Where an accelerated interface's iteration stands after a step. */
typedef struct calor_convergence {
  double residual;          /* max |x~ - x| over the faces [K] */
  double relative_residual; /* |x~ - x|_2 / |x~|_2 [-] */
  int converged;            /* 1 when the registered tolerances hold */
  uint32_t iteration;       /* this answer's iteration in its coupling step, from 1 [-] */
} calor_convergence;

/* The last calor_step's convergence of accelerated `interface`; with
   interface NULL, of all the step's accelerated interfaces together (the
   largest residuals and iteration, converged when all are).
   CALOR_FAILED_PRECONDITION when no accelerated interface (or not that
   one) was answered. */
calor_status calor_step_convergence(calor_domain *domain, const char *interface, calor_convergence *out);

/* How the daemon applies an interface's fluxes (calor_domain_set_exchange). */
typedef enum calor_exchange_method {
  CALOR_EXCHANGE_FLUX = 0, /* as sent */
  CALOR_EXCHANGE_ROBIN = 1 /* q + a (x - T_s), a chosen by the daemon */
} calor_exchange_method;

/*
 * The exchange the following calor_register_interface calls of this handle
 * ask for (docs/coupling.md, "The exchange chosen by the daemon"). With
 * CALOR_EXCHANGE_ROBIN the daemon applies each CALOR_LOAD_FLUX q of the
 * interface, computed by the flow code from the walls x it was last
 * answered, as q + a (x - T_s), with a per face the flow code's conductance
 * -dq/dx that the daemon measures from the coupling steps' iterations (the
 * optimal Robin coefficient; the converged state is the same). fluid_h
 * [W/(m^2 K)] is the coefficient before one is measured (for instance the
 * near-wall cells' conductivity over distance); 0: the flux as sent until
 * then. The parts of a partitioned interface give the same. A bad fluid_h
 * is refused by calor_register_interface, naming "exchange.fluid_h".
 */
calor_status calor_domain_set_exchange(calor_domain *domain, calor_exchange_method method, double fluid_h);

/* The last calor_step's exchange coefficients a of `interface`, one per
   face of this handle's part, into exchange_h [W/(m^2 K)].
   CALOR_FAILED_PRECONDITION when that step applied no exchange to it. */
calor_status calor_step_exchange_h(calor_domain *domain, const char *interface, double *exchange_h, size_t faces);

/*
 * Sub-cycling (docs/coupling.md, "Solid steps longer than the flow's"):
 * solid_dt > 0 makes every following plain calor_step of this handle add
 * its fluxes (every interface sends CALOR_LOAD_FLUX) to the daemon's open
 * window instead of stepping the solid; the solid advances by the window's
 * length with its mean fluxes once that length reaches solid_dt [s], and
 * the walls answered in between are interpolated linearly in time.
 * solid_dt = 0 turns it off (once the window has closed).
 */
calor_status calor_domain_set_solid_dt(calor_domain *domain, double solid_dt);

/* The last calor_step's heat sent in the open window that the solid has
   not taken yet [J] (0 once it closed, or without sub-cycling). */
calor_status calor_step_window_heat(calor_domain *domain, double *heat);

/* The scene's `coupled` boundaries, in scene order (known to handles made by
   create and restore; 0 for calor_domain_open). */
size_t calor_domain_boundary_count(const calor_domain *domain);
/* The i-th boundary's name, or NULL. Owned by the handle. */
const char *calor_domain_boundary_name(const calor_domain *domain, size_t i);

/* The number of surface elements Calor discretises a boundary into. */
calor_status calor_boundary_elements(calor_domain *domain, const char *boundary, size_t *elements);

/*
 * A coupled boundary's surface elements: points (3 per element) [m], outward
 * unit normals (3 per element) and areas [m^2]. `elements` is the length
 * the caller allocated and must equal calor_boundary_elements; any of the
 * three arrays may be NULL.
 */
calor_status calor_read_boundary(calor_domain *domain, const char *boundary, double *points, double *normals,
                                 double *areas, size_t elements);

/* How the flow code's faces fell on the boundary (RegisterInterface). */
typedef struct calor_interface_quality {
  uint64_t faces;                  /* faces registered [-] */
  double max_distance;             /* largest matched face-centre distance from the surface [m] */
  double area_mismatch;            /* (sum face areas - sum element areas) / sum element areas [-] */
  uint64_t unmatched;              /* faces beyond the tolerance [-] */
  int64_t first_unmatched;         /* index of the first unmatched face, -1 if none [-] */
  double solid_area;               /* sum of the boundary's element areas [m^2] */
  double face_area;                /* sum of the matched faces' areas [m^2] */
  uint64_t elements_without_faces; /* elements that receive heat from no face [-] */
  uint32_t parts;                  /* parts the interface is registered in (1: not partitioned) [-] */
  uint64_t part_faces;             /* faces of this handle's part [-] */
  uint64_t part_unmatched;         /* this part's faces beyond the tolerance [-]; first_unmatched
                                      indexes this part's faces */
} calor_interface_quality;

/*
 * Registers the flow code's faces (centres, 3 per face [m]; areas, each > 0
 * [m^2]) on a `coupled` boundary; registering again replaces the map. The
 * interface is then addressed by the boundary's name. tolerance: the largest
 * face-centre distance from the surface that counts as on it [m], 0 for the
 * default (the smoothing length). allow_unmatched: 0 refuses a face beyond
 * the tolerance (CALOR_INVALID_ARGUMENT); 1 leaves it unmapped (its load is
 * ignored, its wall temperature NaN). quality may be NULL.
 */
calor_status calor_register_interface(calor_domain *domain, const char *boundary, const double *centres,
                                      const double *areas, size_t faces, double tolerance, int allow_unmatched,
                                      calor_interface_quality *quality);

/* ------------------------------------------------------------------ */
/* Coupling steps                                                      */
/* ------------------------------------------------------------------ */

typedef enum calor_load_kind {
  /* no new load: the interface keeps the one it had (t_wall still read) */
  CALOR_LOAD_KEEP = 0,
  /* q: heat flux into the solid [W/m^2] */
  CALOR_LOAD_FLUX = 1,
  /* h [W/(m^2 K)] >= 0 and t_ref [K] > 0: q = h (t_ref - T_wall) */
  CALOR_LOAD_ROBIN = 2,
  /* q + h (t_ref - T_wall) per face: a face chooses with h = 0 or q = 0 */
  CALOR_LOAD_MIXED = 3,
  /* MIXED plus radiation = the net radiative flux into the solid your
     radiation model computed [W/m^2]: q + radiation + h (t_ref - T_wall) */
  CALOR_LOAD_RADIATIVE_FLUX = 4,
  /* MIXED plus radiation = the irradiation G incident on the wall [W/m^2],
     each >= 0: the wall absorbs eps G and emits eps sigma T_wall^4 in the
     solid's own step, eps the emissivity its scene gives the coupled
     boundary (refused without one; docs/coupling.md, "Radiation at a
     coupled wall") */
  CALOR_LOAD_IRRADIATION = 5
} calor_load_kind;

/* One interface's load in a step, and where its wall temperatures go. */
typedef struct calor_load {
  const char *interface; /* the boundary's name */
  int kind;              /* calor_load_kind */
  size_t faces;          /* length of each array below: the registered faces */
  const double *q;       /* FLUX and MIXED [W/m^2] */
  const double *h;       /* ROBIN and MIXED [W/(m^2 K)] */
  const double *t_ref;   /* ROBIN and MIXED [K] */
  double *t_wall;        /* out: wall temperature per face after the step [K]
                            (NaN for unmatched faces), or NULL */
  const double *radiation; /* RADIATIVE_FLUX: q_radiative; IRRADIATION: G [W/m^2]
                              (q, h, t_ref as MIXED); else unused */
} calor_load;

/* Step options; NULL means a plain step with a fresh request id. */
typedef struct calor_step_options {
  /* 1: a tentative step, repeatable (each repeat restarts from the committed
     state) and ended by calor_commit or calor_rollback. 0: a plain step,
     committed by itself. */
  int tentative;
  /* Makes a retry safe: the daemon applies a plain step once per id and
     answers a repeat from memory (result.replayed). NULL or "": a fresh
     random id per call (the library's own retries reuse it). */
  const char *request_id;
  /* 1: run only if the committed state is at exactly expected_time [s]
     (else CALOR_ABORTED, nothing applied). */
  int has_expected_time;
  double expected_time;
  /* This step's deadline [s]; 0 keeps the client's. >= 0. */
  double timeout_s;
} calor_step_options;

/* A step's outcome. */
typedef struct calor_step_result {
  double time;              /* simulated time after the step [s] */
  uint64_t substeps;        /* integrator steps in this coupling step [-] */
  uint64_t cg_iterations;   /* conjugate-gradient iterations (implicit) [-] */
  double heat_in;           /* heat into the solid during the step [J] */
  double interface_heat;    /* sum q A dt of the fluxes sent [J] */
  double energy_change;     /* change of the solid's thermal energy [J] */
  double step_error;        /* |energy_change - heat_in| / max(|..|, |..|) [-] */
  double total_error;       /* the same since t = 0 [-] */
  int tentative;            /* 1 if the step awaits commit or rollback */
  int replayed;             /* 1 if the daemon answered a repeat from memory */
  double committed_time;    /* committed state's time after the step [s] */
  uint64_t committed_steps; /* integrator steps of that state since t = 0 [-] */
  double compute_seconds;   /* the daemon's time setting loads and advancing [s] */
  double server_seconds;    /* the daemon's time in the whole call [s] */
  int attempts;             /* times the step was sent (1 + retries) [-]; the
                               only field written when the step fails */
  double radiative_heat;    /* the radiative part of heat_in through the
                               interfaces: sum q_radiative A dt, and what
                               irradiated walls absorbed less emitted [J] */
} calor_step_result;

/*
 * One coupling step of dt [s] (> 0) with the loads of n_loads interfaces
 * (an interface not listed keeps its loads; n_loads may be 0). After the
 * step, each load's t_wall (when not NULL) receives `faces` wall
 * temperatures; if the daemon answers another count the call fails with
 * CALOR_INVALID_ARGUMENT naming "loads[i].faces" and writes nothing.
 * result may be NULL. On a failure only result->attempts is written: how
 * often the step was sent (docs/coupling.md, "The clients' retry protocol").
 *
 * A plain step carries a request id and, on a retry, the committed time the
 * first attempt started from: after a lost answer the daemon replays its
 * answer, and a daemon that no longer remembers the id (restarted) refuses
 * with CALOR_ABORTED rather than apply the step twice.
 */
calor_status calor_step(calor_domain *domain, double dt, const calor_load *loads, size_t n_loads,
                        const calor_step_options *options, calor_step_result *result);

/*
 * The current wall temperatures of a registered interface, with nothing
 * advanced: those the last step answered (a pending tentative step's while
 * one is pending), or of the initial state before any step. t_wall receives
 * `faces` values [K] (NaN for unmatched faces); another count than the
 * registered faces is CALOR_INVALID_ARGUMENT naming "faces", and nothing is
 * written. time (may be NULL) receives the state's simulated time [s].
 */
calor_status calor_read_wall_temperatures(calor_domain *domain, const char *interface, double *t_wall, size_t faces,
                                          double *time);

/* The solid's response on request (docs/coupling.md, "The solid's
   response"): each face's conductance h_s [W/(m^2 K)] of `interface` for a
   step of dt [s] from the committed state under the loads it holds now,
   with nothing applied (1 + 1 steps of dt in the daemon). Not while a
   tentative step is pending (CALOR_FAILED_PRECONDITION); dt <= 0 is
   CALOR_INVALID_ARGUMENT naming "response_dt". */
calor_status calor_domain_response(calor_domain *domain, const char *interface, double dt, double *h_solid,
                                   size_t faces);

/* Accepts the pending tentative step. A commit repeated right after one that
   was applied (nothing stepped since) answers CALOR_OK again. */
calor_status calor_commit(calor_domain *domain);
/* Discards the pending tentative step: back to the last committed state. */
calor_status calor_rollback(calor_domain *domain);

/* ------------------------------------------------------------------ */
/* Fields, probes, snapshots                                           */
/* ------------------------------------------------------------------ */

/* The temperature field, one per particle [K]; n must equal the particle
   count (calor_domain_get_info). */
calor_status calor_read_temperature(calor_domain *domain, double *values, size_t n);
/* Particle positions, 3 per particle [m]; n is the particle count (the
   buffer holds 3 n doubles). */
calor_status calor_read_positions(calor_domain *domain, double *positions, size_t n);
/* Replaces the temperature field [K] (each finite and > 0); all or nothing.
   n must equal the particle count. */
calor_status calor_write_temperature(calor_domain *domain, const double *values, size_t n);

/* The number of points of the scene's probe `name`. */
calor_status calor_probe_points(calor_domain *domain, const char *name, size_t *n);
/*
 * The probe's temperatures [K] at the current state, n of them (n must equal
 * calor_probe_points); points (3 n [m]) and time (the state's time [s]) may
 * be NULL.
 */
calor_status calor_read_probe(calor_domain *domain, const char *name, double *values, double *points, size_t n,
                              double *time);

/*
 * Writes a snapshot of the committed state into the daemon's state folder as
 * `name` (letters, digits, '-', '_', '.'; NULL or "" for "<domain id>.h5").
 * time (the snapshot's simulated time [s]) and bytes may be NULL.
 */
calor_status calor_snapshot(calor_domain *domain, const char *name, double *time, uint64_t *bytes);

#ifdef __cplusplus
}
#endif

#endif /* CALOR_H */
