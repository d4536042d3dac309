/* A wall under a hot gas, coupled by Robin: 20 steps of 1 s with
   h = 100 W/(m^2 K) and T_gas = 400 K on the slab's coupled face, the flow
   code's faces being Calor's own elements. Then the solid's conductance for
   a next step, and two steps of a flow code far stiffer than the wall
   (q = 2e5 (600 - T_w) at the walls it is answered), iterated until the
   daemon's IQN-ILS says converged, with the daemon's exchange (whose
   coefficient is the flow's measured conductance, 2e5).
     slab_c ADDR SCENE */
#include <stdio.h>
#include <stdlib.h>

#include "calor.h"

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  rewind(f);
  char *s = malloc(n + 1);
  s[fread(s, 1, n, f)] = 0;
  fclose(f);
  return s;
}

int main(int argc, char **argv) {
  if (argc != 3) return fprintf(stderr, "usage: %s ADDR SCENE\n", argv[0]), 2;
  char *scene = slurp(argv[2]);
  if (!scene) return fprintf(stderr, "cannot read %s\n", argv[2]), 1;
  calor_client *c = NULL;
  calor_domain *d = NULL;
  int rc = 1;
  if (calor_connect(argv[1], NULL, NULL, 60.0, &c) != CALOR_OK) {
    fprintf(stderr, "connect: %s\n", calor_client_error_message(c));
    goto out;
  }
  if (calor_domain_create(c, scene, CALOR_BACKEND_DEFAULT, CALOR_PRECISION_DEFAULT, &d) != CALOR_OK) {
    fprintf(stderr, "create: %s (%s)\n", calor_client_error_message(c), calor_client_error_field(c));
    goto out;
  }
  size_t n = 0;
  calor_boundary_elements(d, "wall", &n);
  double *x = malloc(3 * n * sizeof *x), *a = malloc(n * sizeof *a);
  double *h = malloc(n * sizeof *h), *tg = malloc(n * sizeof *tg), *tw = malloc(n * sizeof *tw);
  calor_interface_quality q;
  if (calor_read_boundary(d, "wall", x, NULL, a, n) != CALOR_OK ||
      calor_register_interface(d, "wall", x, a, n, 0.0, 0, &q) != CALOR_OK) {
    fprintf(stderr, "interface: %s\n", calor_domain_error_message(d));
    goto free_arrays;
  }
  for (size_t i = 0; i < n; ++i) h[i] = 100.0, tg[i] = 400.0;
  calor_load load = {"wall", CALOR_LOAD_ROBIN, n, NULL, h, tg, tw, NULL};
  calor_step_result r;
  double heat = 0.0;
  for (int k = 0; k < 20; ++k) {
    if (calor_step(d, 1.0, &load, 1, NULL, &r) != CALOR_OK) {
      fprintf(stderr, "step %d: %s\n", k, calor_domain_error_message(d));
      goto free_arrays;
    }
    heat += r.heat_in;
  }
  double mean = 0.0;
  for (size_t i = 0; i < n; ++i) mean += tw[i] * a[i] / q.solid_area;
  /* The solid's conductance for a next step (a tentative one, rolled back). */
  double *hs = malloc(n * sizeof *hs), *tn = malloc(n * sizeof *tn), conductance = 0.0;
  calor_load next = {"wall", CALOR_LOAD_ROBIN, n, NULL, h, tg, tn, NULL};
  calor_step_options tentative = {1, NULL, 0, 0.0, 0.0};
  if (calor_domain_set_response(d, 1) != CALOR_OK || calor_step(d, 1.0, &next, 1, &tentative, NULL) != CALOR_OK ||
      calor_step_h_solid(d, "wall", hs, n) != CALOR_OK || calor_rollback(d) != CALOR_OK) {
    fprintf(stderr, "response: %s\n", calor_domain_error_message(d));
    free(hs), free(tn);
    goto free_arrays;
  }
  for (size_t i = 0; i < n; ++i) conductance += hs[i] * a[i] / q.solid_area;
  free(hs), free(tn);
  /* The stiff flow code, accelerated by the daemon. */
  calor_acceleration acc = {CALOR_ACCELERATION_IQN_ILS, 0.1, 1e-6, 0.0, -1, 0.0, 0};
  double *qf = malloc(n * sizeof *qf), *tx = malloc(n * sizeof *tx);
  calor_load dn = {"wall", CALOR_LOAD_FLUX, n, qf, NULL, NULL, tx, NULL};
  calor_convergence cv = {0};
  unsigned iterations[2] = {0, 0};
  if (calor_domain_set_acceleration(d, &acc) != CALOR_OK || calor_domain_set_exchange(d, CALOR_EXCHANGE_ROBIN, 0.0) != CALOR_OK ||
      calor_register_interface(d, "wall", x, a, n, 0.0, 0, NULL) != CALOR_OK ||
      calor_read_wall_temperatures(d, "wall", tx, n, NULL) != CALOR_OK) {
    fprintf(stderr, "acceleration: %s (%s)\n", calor_domain_error_message(d), calor_domain_error_field(d));
    free(qf), free(tx);
    goto free_arrays;
  }
  for (int s = 0; s < 2; ++s) {
    for (int k = 0; k < 30 && !cv.converged; ++k) {
      for (size_t i = 0; i < n; ++i) qf[i] = 2e5 * (600.0 - tx[i]);
      if (calor_step(d, 1.0, &dn, 1, &tentative, NULL) != CALOR_OK || calor_step_convergence(d, "wall", &cv) != CALOR_OK) {
        fprintf(stderr, "accelerated step: %s\n", calor_domain_error_message(d));
        free(qf), free(tx);
        goto free_arrays;
      }
    }
    iterations[s] = cv.iteration;
    cv.converged = 0;
    if (calor_commit(d) != CALOR_OK) {
      fprintf(stderr, "commit: %s\n", calor_domain_error_message(d));
      free(qf), free(tx);
      goto free_arrays;
    }
  }
  /* The coefficient the last step answered: the flow's conductance. */
  double alpha = 0.0;
  if (calor_step_exchange_h(d, "wall", tx, n) != CALOR_OK) {
    fprintf(stderr, "exchange: %s\n", calor_domain_error_message(d));
    free(qf), free(tx);
    goto free_arrays;
  }
  for (size_t i = 0; i < n; ++i) alpha += tx[i] * a[i] / q.solid_area;
  free(qf), free(tx);
  printf("t = %g s, faces = %zu, mean wall temperature = %.6f K, heat in = %.6f J, solid conductance = %.3f W/(m2 K), "
         "accelerated iterations = %u+%u, exchange coefficient = %.1f W/(m2 K), energy error = %.3g\n",
         r.time, n, mean, heat, conductance, iterations[0], iterations[1], alpha, r.total_error);
  rc = calor_domain_delete(d, NULL) == CALOR_OK ? 0 : 1;
free_arrays:
  free(x), free(a), free(h), free(tg), free(tw);
out:
  calor_domain_free(d);
  calor_client_free(c);
  free(scene);
  return rc;
}
