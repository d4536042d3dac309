/* Every call of calor.h against a real daemon, with its error paths.
 *
 *   test_calor ADDR              the whole suite
 *   test_calor ADDR victim       builds a slow domain, prints its id and the
 *                                step length, then runs a long plain step
 *                                (the test harness kills it mid-step)
 *   test_calor ADDR survivor ID DT
 *                                after the kill: the domain is committed at
 *                                0 or DT, not pending, and steps again
 *   test_calor ADDR dead         the daemon at ADDR is gone: UNAVAILABLE
 *   test_calor ADDR secure CA TOKEN
 *                                ADDR (localhost:PORT) serves TLS with the
 *                                certificate CA and wants the bearer TOKEN
 *
 * Prints "calor C client: N checks passed" and exits 0, or the first failed
 * check with the handle's error and exits 1. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "calor.h"

static int checks = 0;

#define CHECK(cond, ...)                                           \
  do {                                                             \
    ++checks;                                                      \
    if (!(cond)) {                                                 \
      fprintf(stderr, "%s:%d: check failed: %s\n  ", __FILE__, __LINE__, #cond); \
      fprintf(stderr, __VA_ARGS__);                                \
      fprintf(stderr, "\n");                                       \
      exit(1);                                                     \
    }                                                              \
  } while (0)

/* Whether an error's field names `want` (NULL: any field will do). */
static int names(const char *field, const char *want) { return want == NULL || strstr(field, want) != NULL; }

/* A call that must succeed on a domain handle. */
#define OK_D(d, call)                                                                              \
  do {                                                                                             \
    calor_status s_ = (call);                                                                      \
    CHECK(s_ == CALOR_OK, "%s: %s (field '%s')", calor_status_name(s_), calor_domain_error_message(d), \
          calor_domain_error_field(d));                                                            \
  } while (0)

#define OK_C(c, call)                                                                              \
  do {                                                                                             \
    calor_status s_ = (call);                                                                      \
    CHECK(s_ == CALOR_OK, "%s: %s (field '%s')", calor_status_name(s_), calor_client_error_message(c), \
          calor_client_error_field(c));                                                            \
  } while (0)

/* A call that must fail with `code`, its error naming `field` (NULL: any). */
#define FAILS_D(d, call, code, field)                                                               \
  do {                                                                                              \
    calor_status s_ = (call);                                                                       \
    CHECK(s_ == (code), "got %s, wanted %s: %s", calor_status_name(s_), calor_status_name(code),   \
          calor_domain_error_message(d));                                                           \
    CHECK(strlen(calor_domain_error_message(d)) > 0, "no message");                                 \
    CHECK(names(calor_domain_error_field(d), (field)), "field '%s' does not name '%s' (%s)",         \
          calor_domain_error_field(d), (field) ? (const char *)(field) : "", calor_domain_error_message(d)); \
  } while (0)

#define FAILS_C(c, call, code, field)                                                               \
  do {                                                                                              \
    calor_status s_ = (call);                                                                       \
    CHECK(s_ == (code), "got %s, wanted %s: %s", calor_status_name(s_), calor_status_name(code),   \
          calor_client_error_message(c));                                                           \
    CHECK(strlen(calor_client_error_message(c)) > 0, "no message");                                 \
    CHECK(names(calor_client_error_field(c), (field)), "field '%s' does not name '%s' (%s)",         \
          calor_client_error_field(c), (field) ? (const char *)(field) : "", calor_client_error_message(c)); \
  } while (0)

/* A steel slab LX x 0.05 x 0.05 m at 300 K, spacing DX, its x+ face coupled,
   a probe on its axis. */
static char *slab(double lx, double dx) {
  static char buf[2048];
  snprintf(buf, sizeof buf,
           "[numerics]\nspacing = %.17g\nbackend = \"cpu\"\nprecision = \"f64\"\n"
           "[[material]]\nname = \"steel\"\ndensity = 7800.0\nspecific_heat = 500.0\nconductivity = 20.0\n"
           "[[body]]\nname = \"wall\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\n"
           "shape = { type = \"box\", min = [0.0, 0.0, 0.0], max = [%.17g, 0.05, 0.05] }\n"
           "[[boundary]]\nname = \"wet\"\nbody = \"wall\"\nfaces = [\"x+\"]\ntype = \"coupled\"\n"
           "[[probe]]\nname = \"axis\"\npoints = [[%.17g, 0.025, 0.025], [%.17g, 0.025, 0.025]]\n",
           dx, lx, lx / 2, lx);
  return buf;
}

static calor_client *connect_or_die(const char *addr, double timeout) {
  calor_client *c = NULL;
  calor_status s = calor_connect(addr, NULL, NULL, timeout, &c);
  CHECK(s == CALOR_OK && c != NULL, "connect %s: %s: %s", addr, calor_status_name(s), calor_client_error_message(c));
  return c;
}

/* One thread's work: `steps` plain steps on the domain handle it is given. */
typedef struct {
  calor_domain *d;
  int steps, failures;
  double time;
} worker_t;

static void *work(void *p) {
  worker_t *w = p;
  calor_domain_info info;
  if (calor_domain_get_info(w->d, &info) != CALOR_OK) {
    w->failures++;
    return NULL;
  }
  for (int k = 0; k < w->steps; ++k) {
    calor_step_result r;
    if (calor_step(w->d, info.time_step, NULL, 0, NULL, &r) != CALOR_OK) w->failures++;
  }
  if (calor_domain_get_info(w->d, &info) != CALOR_OK) w->failures++;
  w->time = info.committed_time;
  return NULL;
}

static void threads(calor_client *c) {
  enum { N = 4, STEPS = 20 };
  pthread_t t[N + 2];
  worker_t w[N + 2];
  for (int i = 0; i < N; ++i) {
    w[i] = (worker_t){NULL, STEPS, 0, 0.0};
    OK_C(c, calor_domain_create(c, slab(0.1, 0.01), CALOR_BACKEND_CPU, 0, &w[i].d));
  }
  /* Two more threads on the first domain's handle: six threads, 20 steps each. */
  w[N] = w[N + 1] = (worker_t){w[0].d, STEPS, 0, 0.0};
  for (int i = 0; i < N + 2; ++i) CHECK(pthread_create(&t[i], NULL, work, &w[i]) == 0, "thread %d", i);
  for (int i = 0; i < N + 2; ++i) pthread_join(t[i], NULL);
  calor_domain_info info;
  OK_D(w[0].d, calor_domain_get_info(w[0].d, &info));
  for (int i = 0; i < N + 2; ++i) CHECK(w[i].failures == 0, "thread %d: %d failed calls", i, w[i].failures);
  /* The shared handle's domain took all three threads' steps, the others their own. */
  CHECK(info.steps == 3 * STEPS, "shared domain: %llu steps", (unsigned long long)info.steps);
  for (int i = 1; i < N; ++i) {
    calor_domain_info j;
    OK_D(w[i].d, calor_domain_get_info(w[i].d, &j));
    CHECK(j.steps == STEPS, "domain %d: %llu steps", i, (unsigned long long)j.steps);
  }
  for (int i = 0; i < N; ++i) {
    OK_D(w[i].d, calor_domain_delete(w[i].d, NULL));
    calor_domain_free(w[i].d);
  }
}

/* One rank of a two-part participant: its own connection and handle on the
   domain `id`, its half of the faces (part 1 takes the even faces, part 0
   the odd ones: any numbering will do), three plain steps, two tentative
   iterations and a collective commit; the wall temperatures land in `t`
   at the faces' global indices. */
typedef struct {
  const char *addr, *id;
  int index, faces, failures;
  const double *pts, *areas;
  double *t;
  char error[256];
} rank_t;

static double part_flux(int f, int k) { return 2e4 + 917.3 * sin(0.71 * f) - 3e3 * k; }

static void *rank_work(void *p) {
  rank_t *r = p;
  calor_client *c = NULL;
  calor_domain *d = NULL;
  int mine[512], n = 0;
  double centres[3 * 512], areas[512], q[512], tw[512];
  for (int f = 0; f < r->faces; ++f)
    if (f % 2 != r->index) {
      mine[n] = f;
      memcpy(&centres[3 * n], &r->pts[3 * f], 3 * sizeof(double));
      areas[n++] = r->areas[f];
    }
#define RANK_OK(call)                                                                              \
  do {                                                                                             \
    if ((call) != CALOR_OK) {                                                                      \
      snprintf(r->error, sizeof r->error, "rank %d: %s: %s", r->index, #call,                      \
               d ? calor_domain_error_message(d) : calor_client_error_message(c));                 \
      r->failures++;                                                                               \
      goto done;                                                                                   \
    }                                                                                              \
  } while (0)
  RANK_OK(calor_connect(r->addr, NULL, NULL, 30.0, &c));
  RANK_OK(calor_domain_open(c, r->id, &d));
  RANK_OK(calor_domain_set_part(d, (uint32_t)r->index, 2));
  calor_interface_quality qa;
  RANK_OK(calor_register_interface(d, "wet", centres, areas, (size_t)n, 0.0, 0, &qa));
  if (qa.faces != (uint64_t)r->faces || qa.parts != 2 || qa.part_faces != (uint64_t)n) {
    snprintf(r->error, sizeof r->error, "rank %d: quality %llu faces, %u parts", r->index,
             (unsigned long long)qa.faces, qa.parts);
    r->failures++;
    goto done;
  }
  for (int k = 0; k < 5; ++k) {
    for (int i = 0; i < n; ++i) q[i] = part_flux(mine[i], k);
    calor_load l = {"wet", CALOR_LOAD_FLUX, (size_t)n, q, NULL, NULL, tw, NULL};
    calor_step_options o = {k >= 3, NULL, 0, 0.0, 0.0};
    RANK_OK(calor_step(d, 0.5, &l, 1, &o, NULL));
  }
  RANK_OK(calor_commit(d));
  for (int i = 0; i < n; ++i) r->t[mine[i]] = tw[i];
done:
  calor_domain_free(d);
  calor_client_free(c);
  return NULL;
}

/* Partitioned interfaces from C: two ranks, each its own faces, give the
   whole interface's wall temperatures bit for bit; a rank that does not come
   fails the step of the one that did, ABORTED, naming it. */
static void parts(const char *addr) {
  calor_client *c = connect_or_die(addr, 30.0);
  calor_domain *whole = NULL, *split = NULL;
  OK_C(c, calor_domain_create(c, slab(0.1, 0.01), CALOR_BACKEND_CPU, CALOR_PRECISION_F64, &whole));
  OK_C(c, calor_domain_create(c, slab(0.1, 0.01), CALOR_BACKEND_CPU, CALOR_PRECISION_F64, &split));
  enum { NY = 9, NZ = 11, N = NY * NZ };
  static double pts[3 * N], areas[N], q[N], tw[N], t_parts[N];
  for (int k = 0; k < NZ; ++k)
    for (int j = 0; j < NY; ++j) {
      int f = k * NY + j;
      pts[3 * f] = 0.1, pts[3 * f + 1] = (j + 0.5) * 0.05 / NY, pts[3 * f + 2] = (k + 0.5) * 0.05 / NZ;
      areas[f] = 0.05 * 0.05 / N;
    }
  OK_D(whole, calor_register_interface(whole, "wet", pts, areas, N, 0.0, 0, NULL));
  for (int k = 0; k < 5; ++k) {
    for (int f = 0; f < N; ++f) q[f] = part_flux(f, k);
    calor_load l = {"wet", CALOR_LOAD_FLUX, N, q, NULL, NULL, tw, NULL};
    calor_step_options o = {k >= 3, NULL, 0, 0.0, 0.0};
    OK_D(whole, calor_step(whole, 0.5, &l, 1, &o, NULL));
  }
  OK_D(whole, calor_commit(whole));
  pthread_t th[2];
  rank_t r[2];
  for (int i = 0; i < 2; ++i) {
    r[i] = (rank_t){addr, calor_domain_id(split), i, N, 0, pts, areas, t_parts, ""};
    CHECK(pthread_create(&th[i], NULL, rank_work, &r[i]) == 0, "rank thread %d", i);
  }
  for (int i = 0; i < 2; ++i) pthread_join(th[i], NULL);
  for (int i = 0; i < 2; ++i) CHECK(r[i].failures == 0, "%s", r[i].error);
  for (int f = 0; f < N; ++f)
    CHECK(memcmp(&tw[f], &t_parts[f], sizeof(double)) == 0, "face %d: %.17g whole, %.17g in parts", f, tw[f],
          t_parts[f]);
  /* Rank 0 alone: refused before its deadline, naming rank 1; nothing applied. */
  calor_domain *alone = NULL;
  OK_C(c, calor_domain_open(c, calor_domain_id(split), &alone));
  OK_D(alone, calor_domain_set_part(alone, 0, 2));
  FAILS_D(alone, calor_domain_set_part(alone, 2, 2), CALOR_INVALID_ARGUMENT, "index");
  calor_step_options quick = {0, NULL, 0, 0.0, 0.5};
  FAILS_D(alone, calor_step(alone, 0.5, NULL, 0, &quick, NULL), CALOR_ABORTED, NULL);
  CHECK(strcmp(calor_domain_error_reason(alone), "PARTS_MISSING") == 0, "%s", calor_domain_error_reason(alone));
  CHECK(strcmp(calor_domain_error_detail(alone, "missing_parts"), "1") == 0, "%s",
        calor_domain_error_detail(alone, "missing_parts"));
  calor_domain_info info;
  OK_D(split, calor_domain_get_info(split, &info));
  CHECK(info.committed_time == 2.0 && !info.pending, "committed at %g", info.committed_time);
  OK_D(whole, calor_domain_delete(whole, NULL));
  OK_D(split, calor_domain_delete(split, NULL));
  calor_domain_free(alone);
  calor_domain_free(whole);
  calor_domain_free(split);
  calor_client_free(c);
}

/* The solid's response: with calor_domain_set_response a step answers each
   face's h_s, which is the finite difference of two tentative steps for a
   uniform flux change; a step that did not ask has none to read. */
static void response(const char *addr) {
  calor_client *c = connect_or_die(addr, 30.0);
  calor_domain *d = NULL;
  OK_C(c, calor_domain_create(c, slab(0.1, 0.01), CALOR_BACKEND_CPU, CALOR_PRECISION_F64, &d));
  enum { N = 25 };
  static double pts[3 * N], areas[N], q[N], t0[N], t1[N], h[N];
  for (int f = 0; f < N; ++f) {
    pts[3 * f] = 0.1, pts[3 * f + 1] = (f % 5 + 0.5) * 0.01, pts[3 * f + 2] = (f / 5 + 0.5) * 0.01;
    areas[f] = 1e-4;
  }
  OK_D(d, calor_register_interface(d, "wet", pts, areas, N, 0.0, 0, NULL));
  calor_step_options o = {1, NULL, 0, 0.0, 0.0};
  for (int f = 0; f < N; ++f) q[f] = part_flux(f, 0);
  calor_load l = {"wet", CALOR_LOAD_FLUX, N, q, NULL, NULL, t0, NULL};
  OK_D(d, calor_domain_set_response(d, 1));
  OK_D(d, calor_step(d, 2.0, &l, 1, &o, NULL));
  OK_D(d, calor_step_h_solid(d, "wet", h, N));
  FAILS_D(d, calor_step_h_solid(d, "wet", h, N - 1), CALOR_INVALID_ARGUMENT, "faces");
  OK_D(d, calor_domain_set_response(d, 0));
  for (int f = 0; f < N; ++f) q[f] += 37.0;
  l.t_wall = t1;
  OK_D(d, calor_step(d, 2.0, &l, 1, &o, NULL));
  for (int f = 0; f < N; ++f) {
    /* Exact but for round-off of walls near 300 K against changes of
       hundredths of a kelvin (docs/coupling.md). */
    double fd = 37.0 / (t1[f] - t0[f]);
    CHECK(isfinite(h[f]) && h[f] > 0 && fabs(fd / h[f] - 1) < 1e-6, "face %d: h_s %g, finite difference %g", f, h[f],
          fd);
  }
  FAILS_D(d, calor_step_h_solid(d, "wet", h, N), CALOR_FAILED_PRECONDITION, "interface");
  /* On request, with nothing applied: while the step is pending, refused;
     rolled back, the step's own response (the loads held are its flux). */
  static double hr[N];
  FAILS_D(d, calor_domain_response(d, "wet", 2.0, hr, N), CALOR_FAILED_PRECONDITION, NULL);
  OK_D(d, calor_rollback(d));
  FAILS_D(d, calor_domain_response(d, "wet", -1.0, hr, N), CALOR_INVALID_ARGUMENT, "response_dt");
  OK_D(d, calor_domain_response(d, "wet", 2.0, hr, N));
  for (int f = 0; f < N; ++f)
    CHECK(fabs(hr[f] / h[f] - 1) < 1e-6, "face %d: on request %g, the step's %g", f, hr[f], h[f]);
  /* Acceleration: bad settings are refused by field; an accelerated
     interface answers its convergence, the first iteration of a step first. */
  FAILS_D(d, calor_step_convergence(d, NULL, &(calor_convergence){0}), CALOR_FAILED_PRECONDITION, "interface");
  calor_acceleration acc = {(calor_acceleration_method)7, 0.5, 1e-6, 0.0, -1, 0.0, 0};
  FAILS_D(d, calor_domain_set_acceleration(d, &acc), CALOR_INVALID_ARGUMENT, "acceleration.method");
  acc.method = CALOR_ACCELERATION_AITKEN, acc.relaxation = 1.5;
  OK_D(d, calor_domain_set_acceleration(d, &acc));
  FAILS_D(d, calor_register_interface(d, "wet", pts, areas, N, 0.0, 0, NULL), CALOR_INVALID_ARGUMENT,
          "acceleration.relaxation");
  acc.relaxation = 0.5;
  OK_D(d, calor_domain_set_acceleration(d, &acc));
  OK_D(d, calor_register_interface(d, "wet", pts, areas, N, 0.0, 0, NULL));
  OK_D(d, calor_step(d, 2.0, &l, 1, &o, NULL));
  calor_convergence cv = {0}, all = {0};
  OK_D(d, calor_step_convergence(d, "wet", &cv));
  OK_D(d, calor_step_convergence(d, NULL, &all));
  CHECK(cv.iteration == 1 && cv.residual > 0 && !cv.converged && all.residual == cv.residual, "iteration %u, %g K",
        cv.iteration, cv.residual);
  OK_D(d, calor_step(d, 2.0, &l, 1, &o, NULL));
  OK_D(d, calor_step_convergence(d, "wet", &cv));
  CHECK(cv.iteration == 2, "iteration %u", cv.iteration);
  FAILS_D(d, calor_step_convergence(d, "dry", &cv), CALOR_FAILED_PRECONDITION, "interface");
  OK_D(d, calor_domain_set_acceleration(d, NULL));
  OK_D(d, calor_rollback(d));
  /* Sub-cycling: plain steps of 0.5 s into a window of 2 s, whose heat
     waits in it; no other step while it is open. */
  FAILS_D(d, calor_domain_set_solid_dt(d, -1.0), CALOR_INVALID_ARGUMENT, "solid_dt");
  OK_D(d, calor_domain_set_solid_dt(d, 2.0));
  double waiting = 0.0;
  OK_D(d, calor_step(d, 0.5, &l, 1, NULL, NULL));
  OK_D(d, calor_step_window_heat(d, &waiting));
  double sent = 0.0;
  for (int f = 0; f < N; ++f) sent += q[f] * areas[f] * 0.5;
  CHECK(fabs(waiting - sent) <= 1e-12 * sent, "window heat %g J, sent %g J", waiting, sent);
  OK_D(d, calor_domain_set_solid_dt(d, 0.0));
  FAILS_D(d, calor_step(d, 0.5, &l, 1, NULL, NULL), CALOR_FAILED_PRECONDITION, NULL);
  OK_D(d, calor_domain_delete(d, NULL));
  calor_domain_free(d);
  calor_client_free(c);
}

static void suite(const char *addr) {
  /* ---- connection and its errors */
  CHECK(strcmp(calor_version(), "0.2.0") == 0, "version %s", calor_version());
  CHECK(strcmp(calor_status_name(CALOR_ABORTED), "ABORTED") == 0, "status name");
  calor_client *bad = NULL;
  calor_status s = calor_connect("127.0.0.1:1", NULL, NULL, 5.0, &bad);
  CHECK(s == CALOR_UNAVAILABLE && bad != NULL, "a dead port: %s", calor_status_name(s));
  CHECK(strstr(calor_client_error_message(bad), "127.0.0.1:1") != NULL, "%s", calor_client_error_message(bad));
  calor_domain *none = NULL;
  FAILS_C(bad, calor_domain_create(bad, slab(0.1, 0.01), 0, 0, &none), CALOR_FAILED_PRECONDITION, NULL);
  CHECK(none == NULL, "no handle on failure");
  calor_client_free(bad);
  bad = NULL;
  s = calor_connect("ftp://x:1", NULL, NULL, 1.0, &bad);
  CHECK(s == CALOR_INVALID_ARGUMENT && strcmp(calor_client_error_field(bad), "address") == 0, "scheme");
  calor_client_free(bad);
  bad = NULL;
  s = calor_connect(addr, NULL, NULL, -1.0, &bad);
  CHECK(s == CALOR_INVALID_ARGUMENT && strcmp(calor_client_error_field(bad), "timeout_s") == 0, "negative timeout");
  calor_client_free(bad);
  CHECK(calor_connect(addr, NULL, NULL, 1.0, NULL) == CALOR_INVALID_ARGUMENT, "NULL out");

  calor_client *c = connect_or_die(addr, 30.0);
  FAILS_C(c, calor_client_set_retries(c, -1, 0.1), CALOR_INVALID_ARGUMENT, "retries");
  FAILS_C(c, calor_client_set_retries(c, 2, 100.0), CALOR_INVALID_ARGUMENT, "wait_s");
  OK_C(c, calor_client_set_retries(c, 2, 0.05));
  CHECK(strlen(calor_client_error_message(c)) == 0, "a success clears the error");
  /* The caller's trace context: checked, then sent with the calls below. */
  FAILS_C(c, calor_client_set_trace_context(c, "00-XYZ-00f067aa0ba902b7-01", NULL), CALOR_INVALID_ARGUMENT,
          "traceparent");
  OK_C(c, calor_client_set_trace_context(c, "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01", "calor=1"));

  /* ---- domains */
  calor_domain *d = NULL;
  FAILS_C(c, calor_domain_create(c, "[numerics]\nspacing = -1.0\n", 0, 0, &d), CALOR_INVALID_ARGUMENT, "scene_toml");
  CHECK(strcmp(calor_client_error_reason(c), "INVALID_SCENE") == 0, "reason %s", calor_client_error_reason(c));
  FAILS_C(c, calor_domain_create(c, NULL, 0, 0, &d), CALOR_INVALID_ARGUMENT, "scene_toml");
  FAILS_C(c, calor_domain_create(c, slab(0.1, 0.01), 9, 0, &d), CALOR_INVALID_ARGUMENT, "backend");
  FAILS_C(c, calor_domain_create(c, slab(0.1, 0.01), 0, 0, NULL), CALOR_INVALID_ARGUMENT, "out");
  const char bad_utf8[] = {'a', (char)0xff, 0};
  FAILS_C(c, calor_domain_create(c, bad_utf8, 0, 0, &d), CALOR_INVALID_ARGUMENT, "scene_toml");
  OK_C(c, calor_domain_create(c, slab(0.1, 0.01), CALOR_BACKEND_CPU, CALOR_PRECISION_F64, &d));
  CHECK(d != NULL && strlen(calor_domain_id(d)) > 0, "a domain id");
  calor_domain_info info;
  OK_D(d, calor_domain_get_info(d, &info));
  CHECK(info.particles == 250 && info.backend == CALOR_BACKEND_CPU && info.precision == CALOR_PRECISION_F64,
        "info: %llu particles", (unsigned long long)info.particles);
  CHECK(info.time == 0.0 && !info.pending && info.time_step > 0.0, "fresh domain");
  FAILS_D(d, calor_domain_get_info(d, NULL), CALOR_INVALID_ARGUMENT, "info");

  calor_domain *missing = NULL;
  FAILS_C(c, calor_domain_open(c, "no-such-domain", &missing), CALOR_NOT_FOUND, NULL);
  CHECK(missing == NULL, "no handle for an unknown id");
  calor_domain *again = NULL;
  OK_C(c, calor_domain_open(c, calor_domain_id(d), &again));
  CHECK(strcmp(calor_domain_id(again), calor_domain_id(d)) == 0, "open by id");
  CHECK(calor_domain_boundary_count(again) == 0, "open knows no boundary names");

  calor_id_list *ids = NULL;
  OK_C(c, calor_list_domains(c, &ids));
  int listed = 0;
  for (size_t i = 0; i < calor_id_list_len(ids); ++i)
    listed += strcmp(calor_id_list_get(ids, i), calor_domain_id(d)) == 0;
  CHECK(listed == 1, "the domain is listed once");
  CHECK(calor_id_list_get(ids, calor_id_list_len(ids)) == NULL, "past the end");
  calor_id_list_free(ids);

  /* ---- boundaries and the interface */
  CHECK(calor_domain_boundary_count(d) == 1 && strcmp(calor_domain_boundary_name(d, 0), "wet") == 0, "boundary");
  CHECK(calor_domain_boundary_name(d, 1) == NULL, "past the end");
  size_t n = 0;
  OK_D(d, calor_boundary_elements(d, "wet", &n));
  size_t n2 = 0;
  OK_D(again, calor_boundary_elements(again, "wet", &n2));
  CHECK(n == 25 && n2 == n, "25 elements on x+ (%zu, %zu)", n, n2);
  FAILS_D(d, calor_boundary_elements(d, "dry", &n2), CALOR_NOT_FOUND, NULL);
  double *pts = malloc(3 * n * sizeof(double)), *nrm = malloc(3 * n * sizeof(double));
  double *areas = malloc(n * sizeof(double));
  FAILS_D(d, calor_read_boundary(d, "wet", pts, nrm, areas, n - 1), CALOR_INVALID_ARGUMENT, "elements");
  OK_D(d, calor_read_boundary(d, "wet", pts, nrm, areas, n));
  double area = 0;
  for (size_t i = 0; i < n; ++i) {
    area += areas[i];
    CHECK(fabs(pts[3 * i] - 0.1) < 1e-12 && nrm[3 * i] == 1.0, "element %zu on x+", i);
  }
  /* 0.05 x 0.05 m: the elements' areas sum to the face's (to rounding). */
  CHECK(fabs(area - 0.0025) < 1e-15, "area %.17g", area);

  calor_interface_quality q;
  FAILS_D(d, calor_register_interface(d, "wet", NULL, areas, n, 0, 0, &q), CALOR_INVALID_ARGUMENT, "centres");
  double saved = areas[3];
  areas[3] = NAN;
  FAILS_D(d, calor_register_interface(d, "wet", pts, areas, n, 0, 0, &q), CALOR_INVALID_ARGUMENT, "areas");
  areas[3] = saved;
  pts[0] = 5.0; /* far off the wall */
  FAILS_D(d, calor_register_interface(d, "wet", pts, areas, n, 0, 0, &q), CALOR_INVALID_ARGUMENT, NULL);
  OK_D(d, calor_register_interface(d, "wet", pts, areas, n, 0, 1, &q));
  CHECK(q.unmatched == 1 && q.first_unmatched == 0, "one face left unmatched (%llu)", (unsigned long long)q.unmatched);
  pts[0] = 0.1;
  OK_D(d, calor_register_interface(d, "wet", pts, areas, n, 0, 0, &q));
  CHECK(q.faces == n && q.unmatched == 0 && q.first_unmatched == -1 && q.max_distance < 1e-12, "quality");
  CHECK(fabs(q.area_mismatch) < 1e-12 && fabs(q.solid_area - 0.0025) < 1e-15, "areas match");

  /* ---- steps: flux, Robin, mixed, and their errors */
  double *flux = malloc(n * sizeof(double)), *h = malloc(n * sizeof(double));
  double *tref = malloc(n * sizeof(double)), *tw = malloc(n * sizeof(double));
  for (size_t i = 0; i < n; ++i) flux[i] = 1e4, h[i] = 100.0, tref[i] = 400.0, tw[i] = -1.0;
  double dt = 10 * info.time_step;
  calor_load load = {"wet", CALOR_LOAD_FLUX, n, flux, NULL, NULL, tw, NULL};
  calor_step_result r;
  OK_D(d, calor_step(d, dt, &load, 1, NULL, &r));
  CHECK(fabs(r.time - dt) < 1e-15 && r.substeps >= 10 && !r.tentative && r.attempts == 1, "a plain step");
  /* The flux in: 1e4 W/m^2 x 0.0025 m^2 x dt; the energy balance holds to
     rounding (f64, a few hundred particles). */
  CHECK(fabs(r.interface_heat - 1e4 * 0.0025 * dt) < 1e-9 * r.interface_heat, "interface heat %.17g", r.interface_heat);
  CHECK(r.step_error < 1e-12, "energy balance %g", r.step_error);
  /* Heated, and finite: the values are the daemon's (tests/service.rs checks them). */
  for (size_t i = 0; i < n; ++i) CHECK(tw[i] > 300.0 && tw[i] < 400.0, "heated wall %zu: %g", i, tw[i]);
  FAILS_D(d, calor_step(d, 0.0, &load, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "dt");
  FAILS_D(d, calor_step(d, NAN, &load, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "dt");
  flux[7] = NAN;
  FAILS_D(d, calor_step(d, dt, &load, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "q");
  flux[7] = 1e4;
  calor_load short_load = {"wet", CALOR_LOAD_FLUX, n - 1, flux, NULL, NULL, NULL, NULL};
  FAILS_D(d, calor_step(d, dt, &short_load, 1, NULL, &r), CALOR_INVALID_ARGUMENT, NULL);
  calor_load unknown = {"dry", CALOR_LOAD_FLUX, n, flux, NULL, NULL, NULL, NULL};
  FAILS_D(d, calor_step(d, dt, &unknown, 1, NULL, &r), CALOR_NOT_FOUND, NULL);
  calor_load null_q = {"wet", CALOR_LOAD_FLUX, n, NULL, NULL, NULL, NULL, NULL};
  FAILS_D(d, calor_step(d, dt, &null_q, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "loads[0].q");
  calor_load bad_kind = {"wet", 9, n, flux, NULL, NULL, NULL, NULL};
  FAILS_D(d, calor_step(d, dt, &bad_kind, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "loads[0].kind");
  FAILS_D(d, calor_step(d, dt, NULL, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "loads");
  /* A t_wall buffer of the wrong length: the step is applied, nothing written. */
  calor_load wrong_out = {"wet", CALOR_LOAD_KEEP, n + 3, NULL, NULL, NULL, tw, NULL};
  tw[0] = -7.0;
  FAILS_D(d, calor_step(d, dt, &wrong_out, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "loads[0].faces");
  CHECK(tw[0] == -7.0, "nothing written into a buffer of the wrong length");
  OK_D(d, calor_domain_get_info(d, &info));
  CHECK(fabs(info.time - 2 * dt) < 1e-15, "the refused steps applied nothing but the last (%g)", info.time);

  calor_load robin = {"wet", CALOR_LOAD_ROBIN, n, NULL, h, tref, tw, NULL};
  OK_D(d, calor_step(d, dt, &robin, 1, NULL, &r));
  CHECK(r.heat_in > 0 && r.interface_heat == 0.0, "Robin heats from 400 K (%g J)", r.heat_in);
  h[2] = -1.0;
  FAILS_D(d, calor_step(d, dt, &robin, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "h");
  h[2] = 100.0;
  calor_load mixed = {"wet", CALOR_LOAD_MIXED, n, flux, h, tref, tw, NULL};
  OK_D(d, calor_step(d, dt, &mixed, 1, NULL, &r));
  CHECK(r.heat_in > r.interface_heat && r.interface_heat > 0, "mixed: flux and convection");
  /* A net radiative flux is applied as a flux and reported as radiative
     heat; an irradiation needs the boundary's emissivity, which this one
     has not. */
  double *qrad = malloc(n * sizeof(double));
  for (size_t i = 0; i < n; ++i) qrad[i] = 5e3;
  calor_load radiative = {"wet", CALOR_LOAD_RADIATIVE_FLUX, n, flux, h, tref, tw, qrad};
  calor_step_options trial = {1, NULL, 0, 0.0, 0.0}; /* tentative, rolled back: the times below stay */
  OK_D(d, calor_step(d, dt, &radiative, 1, &trial, &r));
  OK_D(d, calor_rollback(d));
  CHECK(fabs(r.radiative_heat - 5e3 * 0.0025 * dt) < 1e-9 * r.radiative_heat, "radiative heat %.17g", r.radiative_heat);
  CHECK(fabs(r.interface_heat - 1.5e4 * 0.0025 * dt) < 1e-9 * r.interface_heat, "interface heat with radiation");
  calor_load irradiated = {"wet", CALOR_LOAD_IRRADIATION, n, flux, h, tref, tw, qrad};
  FAILS_D(d, calor_step(d, dt, &irradiated, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "loads[0].irradiation");
  calor_load no_radiation = {"wet", CALOR_LOAD_RADIATIVE_FLUX, n, flux, h, tref, tw, NULL};
  FAILS_D(d, calor_step(d, dt, &no_radiation, 1, NULL, &r), CALOR_INVALID_ARGUMENT, "loads[0].radiation");
  free(qrad);
  /* No loads: the interface keeps its last (mixed) load. */
  OK_D(d, calor_step(d, dt, NULL, 0, NULL, &r));
  CHECK(r.heat_in > 0, "kept loads");

  /* ---- retry safety: a repeated request id is replayed, a wrong expected time aborted */
  calor_step_options o = {0, "c-test-step-1", 0, 0.0, 0.0};
  OK_D(d, calor_step(d, dt, &load, 1, &o, &r));
  double t_once = r.time;
  CHECK(!r.replayed, "first send applied");
  OK_D(d, calor_step(d, dt, &load, 1, &o, &r));
  CHECK(r.replayed && r.time == t_once, "a repeat is replayed, not applied (%g vs %g)", r.time, t_once);
  o.request_id = NULL;
  o.has_expected_time = 1;
  o.expected_time = t_once + 1.0;
  FAILS_D(d, calor_step(d, dt, &load, 1, &o, &r), CALOR_ABORTED, NULL);
  CHECK(strcmp(calor_domain_error_reason(d), "STALE_STATE") == 0, "reason %s", calor_domain_error_reason(d));
  const char *ct = calor_domain_error_detail(d, "committed_time");
  CHECK(ct != NULL && fabs(atof(ct) - t_once) < 1e-12, "committed_time detail %s", ct ? ct : "(none)");
  CHECK(calor_domain_error_detail(d, "no-such-key") == NULL, "unknown detail");
  o.expected_time = t_once;
  OK_D(d, calor_step(d, dt, &load, 1, &o, &r));

  /* ---- tentative steps, commit and rollback */
  OK_D(d, calor_domain_get_info(d, &info));
  double committed = info.time;
  calor_step_options tent = {1, NULL, 0, 0.0, 0.0};
  OK_D(d, calor_step(d, dt, &load, 1, &tent, &r));
  CHECK(r.tentative && r.committed_time == committed, "tentative");
  double first = tw[0];
  OK_D(d, calor_step(d, dt, &load, 1, &tent, &r));
  CHECK(tw[0] == first, "a repeated tentative step restarts from the committed state (bit for bit)");
  FAILS_D(d, calor_step(d, dt, &load, 1, NULL, &r), CALOR_FAILED_PRECONDITION, NULL);
  OK_D(d, calor_rollback(d));
  OK_D(d, calor_domain_get_info(d, &info));
  CHECK(!info.pending && info.time == committed, "rolled back");
  FAILS_D(d, calor_commit(d), CALOR_FAILED_PRECONDITION, NULL);
  OK_D(d, calor_step(d, dt, &load, 1, &tent, &r));
  OK_D(d, calor_commit(d));
  OK_D(d, calor_domain_get_info(d, &info));
  CHECK(!info.pending && fabs(info.committed_time - committed - dt) < 1e-15, "committed");

  /* ---- wall temperatures without a step; KEEP as leaving the interface out */
  double *seen = malloc(n * sizeof(double)), *kept = malloc(n * sizeof(double)), t_read = -1.0;
  OK_D(d, calor_read_wall_temperatures(d, "wet", seen, n, &t_read));
  CHECK(memcmp(seen, tw, n * sizeof(double)) == 0, "the walls read are the last step's, bit for bit");
  CHECK(t_read == info.time, "read at %g, the state is at %g", t_read, info.time);
  OK_D(d, calor_domain_get_info(d, &info));
  CHECK(info.time == t_read && !info.pending, "reading advanced nothing");
  OK_D(d, calor_read_wall_temperatures(d, "wet", seen, n, NULL));
  FAILS_D(d, calor_read_wall_temperatures(d, "wet", seen, n - 1, NULL), CALOR_INVALID_ARGUMENT, "faces");
  FAILS_D(d, calor_read_wall_temperatures(d, "dry", seen, n, NULL), CALOR_NOT_FOUND, NULL);
  FAILS_D(d, calor_read_wall_temperatures(d, NULL, seen, n, NULL), CALOR_INVALID_ARGUMENT, "interface");
  calor_load keep = {"wet", CALOR_LOAD_KEEP, n, NULL, NULL, NULL, kept, NULL};
  OK_D(d, calor_step(d, dt, &keep, 1, &tent, &r));
  OK_D(d, calor_rollback(d));
  OK_D(d, calor_step(d, dt, NULL, 0, &tent, &r));
  OK_D(d, calor_read_wall_temperatures(d, "wet", seen, n, &t_read));
  CHECK(memcmp(seen, kept, n * sizeof(double)) == 0, "KEEP steps as no load, bit for bit; read while pending");
  /* The pending step's clock: dt past the committed one, to the f64 rounding
     of a clock of a few hundred seconds (ulp 1e-13). */
  CHECK(fabs(t_read - info.time - dt) < 1e-12 * t_read, "the pending step's state is read (%.17g, %.17g + %.17g)", t_read,
        info.time, dt);
  OK_D(d, calor_rollback(d));
  free(seen);
  free(kept);

  /* ---- fields */
  size_t np = (size_t)info.particles;
  double *t = malloc(np * sizeof(double)), *x = malloc(3 * np * sizeof(double));
  FAILS_D(d, calor_read_temperature(d, t, np - 1), CALOR_INVALID_ARGUMENT, "n");
  FAILS_D(d, calor_read_temperature(d, NULL, np), CALOR_INVALID_ARGUMENT, "values");
  OK_D(d, calor_read_temperature(d, t, np));
  OK_D(d, calor_read_positions(d, x, np));
  double tmax = 0;
  for (size_t i = 0; i < np; ++i) {
    CHECK(x[3 * i] > 0 && x[3 * i] < 0.1 && t[i] >= 300.0 - 1e-9, "particle %zu", i);
    tmax = t[i] > tmax ? t[i] : tmax;
  }
  CHECK(tmax > 300.0, "heated");
  for (size_t i = 0; i < np; ++i) t[i] = 350.0 + x[3 * i];
  OK_D(d, calor_write_temperature(d, t, np));
  OK_D(d, calor_read_temperature(d, t, np));
  CHECK(t[5] == 350.0 + x[15], "written and read back");
  t[9] = -1.0;
  FAILS_D(d, calor_write_temperature(d, t, np), CALOR_INVALID_ARGUMENT, NULL);
  FAILS_D(d, calor_write_temperature(d, t, np - 1), CALOR_INVALID_ARGUMENT, NULL);
  OK_D(d, calor_read_temperature(d, t, np));
  CHECK(t[9] == 350.0 + x[27], "a refused write changed nothing");

  /* ---- probes */
  size_t pn = 0;
  OK_D(d, calor_probe_points(d, "axis", &pn));
  CHECK(pn == 2, "two probe points");
  double pv[2], pp[6], ptime = -1;
  OK_D(d, calor_read_probe(d, "axis", pv, pp, pn, &ptime));
  CHECK(pp[0] == 0.05 && pp[3] == 0.1 && ptime == info.time, "probe points and time");
  /* The field is 350 K + x: the probes read it back (interpolation of a
     linear field is exact up to rounding). */
  CHECK(fabs(pv[0] - 350.05) < 1e-9, "probe at the centre %.12g", pv[0]);
  FAILS_D(d, calor_read_probe(d, "axis", pv, NULL, 1, NULL), CALOR_INVALID_ARGUMENT, "n");
  FAILS_D(d, calor_probe_points(d, "nowhere", &pn), CALOR_NOT_FOUND, "name");
  CHECK(strstr(calor_domain_error_message(d), "axis") != NULL, "lists the probes: %s", calor_domain_error_message(d));

  /* ---- snapshot and restore */
  double st = -1;
  uint64_t bytes = 0;
  OK_D(d, calor_snapshot(d, "c-test.h5", &st, &bytes));
  CHECK(st == info.committed_time && bytes > 0, "snapshot at %g, %llu bytes", st, (unsigned long long)bytes);
  FAILS_D(d, calor_snapshot(d, "../escape.h5", NULL, NULL), CALOR_INVALID_ARGUMENT, "name");
  calor_domain *r2 = NULL;
  OK_C(c, calor_domain_restore(c, "c-test.h5", 0, 0, &r2));
  CHECK(strcmp(calor_domain_id(r2), calor_domain_id(d)) != 0, "a new domain");
  double *t2 = malloc(np * sizeof(double));
  OK_D(r2, calor_read_temperature(r2, t2, np));
  CHECK(memcmp(t, t2, np * sizeof(double)) == 0, "restored bit for bit");
  CHECK(calor_domain_boundary_count(r2) == 1, "restored boundaries");
  calor_domain *r3 = r2;
  FAILS_C(c, calor_domain_restore(c, "no-such.h5", 0, 0, &r3), CALOR_NOT_FOUND, NULL);
  CHECK(r3 == NULL, "no handle for a missing snapshot");

  /* ---- deadline: a step longer than its timeout, no retries */
  calor_client *hasty = connect_or_die(addr, 30.0);
  OK_C(hasty, calor_client_set_retries(hasty, 0, 0.0));
  calor_domain *slow = NULL;
  OK_C(hasty, calor_domain_create(hasty, slab(0.4, 0.005), CALOR_BACKEND_CPU, 0, &slow));
  calor_domain_info si;
  OK_D(slow, calor_domain_get_info(slow, &si));
  calor_step_options quick = {0, NULL, 0, 0.0, 0.01};
  FAILS_D(slow, calor_step(slow, 2000 * si.time_step, NULL, 0, &quick, &r), CALOR_DEADLINE_EXCEEDED, NULL);
  OK_D(slow, calor_domain_delete(slow, NULL));
  calor_domain_free(slow);
  calor_client_free(hasty);

  /* ---- threads: four domains stepped at once through one connection,
     and one handle shared by two threads (its calls serialised) */
  threads(c);
  parts(addr);
  response(addr);

  /* ---- delete; the handles go in any order */
  uint64_t freed = 0;
  OK_D(r2, calor_domain_delete(r2, &freed));
  CHECK(freed > 0, "freed bytes");
  FAILS_D(r2, calor_domain_get_info(r2, &info), CALOR_NOT_FOUND, NULL);
  calor_client_free(c); /* the domain handles keep the connection */
  OK_D(d, calor_domain_delete(d, NULL));
  FAILS_D(again, calor_commit(again), CALOR_NOT_FOUND, NULL);
  calor_domain_free(r2);
  calor_domain_free(again);
  calor_domain_free(d);
  free(pts), free(nrm), free(areas), free(flux), free(h), free(tref), free(tw), free(t), free(x), free(t2);
}

/* A domain whose plain step takes seconds; prints "ID DT" and runs it. */
static void victim(const char *addr) {
  calor_client *c = connect_or_die(addr, 0.0);
  calor_domain *d = NULL;
  OK_C(c, calor_domain_create(c, slab(0.4, 0.004), CALOR_BACKEND_CPU, 0, &d));
  calor_domain_info info;
  OK_D(d, calor_domain_get_info(d, &info));
  double dt = 5000 * info.time_step;
  printf("%s %.17g\n", calor_domain_id(d), dt);
  fflush(stdout);
  calor_step_result r;
  OK_D(d, calor_step(d, dt, NULL, 0, NULL, &r));
  printf("the step ended before the kill\n");
}

/* After the victim's kill: the daemon undoes a plain step whose caller is
   gone (it stops at its next integrator step), so the domain is committed
   where it was, at 0, and the next step starts from there. */
static void survivor(const char *addr, const char *id, double dt) {
  calor_client *c = connect_or_die(addr, 60.0);
  calor_domain *d = NULL;
  OK_C(c, calor_domain_open(c, id, &d));
  calor_domain_info info;
  OK_D(d, calor_domain_get_info(d, &info));
  calor_step_result r;
  /* Waits for the domain's lock until the killed step has been undone. */
  OK_D(d, calor_step(d, info.time_step, NULL, 0, NULL, &r));
  CHECK(r.committed_time == info.time_step && r.committed_steps == 1, "the killed step of %g s left nothing: now at %.17g",
        dt, r.committed_time);
  CHECK(r.total_error < 1e-12, "energy balanced since t = 0 (%g)", r.total_error);
  OK_D(d, calor_domain_get_info(d, &info));
  CHECK(!info.pending && info.time == info.committed_time && info.steps == 1, "committed, nothing pending");
  printf("survivor: the killed step was undone; committed at %.17g\n", info.committed_time);
  OK_D(d, calor_domain_delete(d, NULL));
  calor_domain_free(d);
  calor_client_free(c);
}

/* A daemon with TLS and a token: the connection's three settings. */
static void secure(const char *addr, const char *ca, const char *token) {
  calor_client *c = NULL;
  OK_C(c, calor_connect(addr, token, ca, 30.0, &c));
  calor_id_list *ids = NULL;
  OK_C(c, calor_list_domains(c, &ids));
  calor_id_list_free(ids);
  calor_domain *d = NULL;
  OK_C(c, calor_domain_create(c, slab(0.1, 0.01), CALOR_BACKEND_CPU, 0, &d));
  calor_step_result r;
  OK_D(d, calor_step(d, 1.0, NULL, 0, NULL, &r));
  OK_D(d, calor_domain_delete(d, NULL));
  calor_domain_free(d);
  calor_client_free(c);

  /* No token, or a wrong one: UNAUTHENTICATED on the first call. */
  const char *tokens[] = {NULL, "not-the-token"};
  for (int i = 0; i < 2; ++i) {
    c = NULL;
    OK_C(c, calor_connect(addr, tokens[i], ca, 30.0, &c));
    ids = NULL;
    FAILS_C(c, calor_list_domains(c, &ids), CALOR_UNAUTHENTICATED, NULL);
    CHECK(ids == NULL, "no list");
    calor_client_free(c);
  }
  /* Plain text to the TLS port: refused, never a hang. */
  char plain[256];
  snprintf(plain, sizeof plain, "http://%s", addr);
  c = NULL;
  calor_status s = calor_connect(plain, token, NULL, 10.0, &c);
  if (s == CALOR_OK) {
    ids = NULL;
    s = calor_list_domains(c, &ids);
    calor_id_list_free(ids);
  }
  CHECK(s != CALOR_OK && strlen(calor_client_error_message(c)) > 0, "plain text to TLS: %s", calor_status_name(s));
  calor_client_free(c);
  /* A CA file that does not exist. */
  c = NULL;
  FAILS_C(c, calor_connect(addr, token, "/nonexistent/ca.pem", 10.0, &c), CALOR_INVALID_ARGUMENT, "ca_file");
  calor_client_free(c);
  /* A token a header cannot carry. */
  c = NULL;
  FAILS_C(c, calor_connect(addr, "bad\ntoken", ca, 10.0, &c), CALOR_INVALID_ARGUMENT, "token");
  calor_client_free(c);
}

static void dead(const char *addr) {
  calor_client *c = NULL;
  calor_status s = calor_connect(addr, NULL, NULL, 2.0, &c);
  CHECK(s == CALOR_UNAVAILABLE, "a stopped daemon: %s: %s", calor_status_name(s), calor_client_error_message(c));
  calor_client_free(c);
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s ADDR [victim | survivor ID DT | dead | secure CA TOKEN]\n", argv[0]);
    return 2;
  }
  if (argc == 2)
    suite(argv[1]);
  else if (strcmp(argv[2], "victim") == 0)
    victim(argv[1]);
  else if (strcmp(argv[2], "survivor") == 0 && argc == 5)
    survivor(argv[1], argv[3], atof(argv[4]));
  else if (strcmp(argv[2], "dead") == 0)
    dead(argv[1]);
  else if (strcmp(argv[2], "secure") == 0 && argc == 5)
    secure(argv[1], argv[3], argv[4]);
  else
    return 2;
  printf("calor C client: %d checks passed\n", checks);
  return 0;
}
