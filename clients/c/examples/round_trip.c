/* The coupling step's round trip through the C client, on a domain the
   caller made (calor bench --coupling --client c=PATH runs it on the
   bench's own domains, after the Rust client):
     round_trip ADDR DOMAIN_ID BOUNDARY REPEATS
   One warm-up step, then REPEATS plain steps of one integrator step each
   with a flux per face; prints the medians and the fastest:
     round_trip_ms=... min_ms=... server_ms=... transport_ms=...
   (transport: the median of round trip - the daemon's time, per step). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "calor.h"

static int by_value(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, int n) {
  qsort(v, n, sizeof *v, by_value);
  return v[n / 2];
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
  if (argc != 5) return fprintf(stderr, "usage: %s ADDR DOMAIN_ID BOUNDARY REPEATS\n", argv[0]), 2;
  int repeats = atoi(argv[4]);
  if (repeats < 1) return fprintf(stderr, "REPEATS must be at least 1\n"), 2;
  calor_client *c = NULL;
  calor_domain *d = NULL;
  if (calor_connect(argv[1], NULL, NULL, 0.0, &c) != CALOR_OK || calor_domain_open(c, argv[2], &d) != CALOR_OK)
    return fprintf(stderr, "%s\n", calor_client_error_message(c)), 1;
  calor_domain_info info;
  size_t n = 0;
  if (calor_domain_get_info(d, &info) != CALOR_OK || calor_boundary_elements(d, argv[3], &n) != CALOR_OK)
    return fprintf(stderr, "%s\n", calor_domain_error_message(d)), 1;
  double *q = malloc(n * sizeof *q), *tw = malloc(n * sizeof *tw);
  double *rtt = malloc(repeats * sizeof *rtt), *server = malloc(repeats * sizeof *server);
  double *transport = malloc(repeats * sizeof *transport);
  calor_load load = {argv[3], CALOR_LOAD_FLUX, n, q, NULL, NULL, tw, NULL};
  double fastest = 1e300;
  for (int k = 0; k <= repeats; ++k) {
    for (size_t f = 0; f < n; ++f) q[f] = 1e4 + (double)(f + k); /* as the Rust client sends */
    calor_step_result r;
    double t0 = now();
    if (calor_step(d, info.time_step, &load, 1, NULL, &r) != CALOR_OK)
      return fprintf(stderr, "step %d: %s\n", k, calor_domain_error_message(d)), 1;
    double dt = now() - t0;
    if (k == 0) continue; /* warm-up */
    rtt[k - 1] = dt;
    server[k - 1] = r.server_seconds;
    transport[k - 1] = dt - r.server_seconds;
    fastest = dt < fastest ? dt : fastest;
  }
  printf("round_trip_ms=%.6f min_ms=%.6f server_ms=%.6f transport_ms=%.6f faces=%zu\n", 1e3 * median(rtt, repeats),
         1e3 * fastest, 1e3 * median(server, repeats), 1e3 * median(transport, repeats), n);
  free(q), free(tw), free(rtt), free(server), free(transport);
  calor_domain_free(d);
  calor_client_free(c);
  return 0;
}
