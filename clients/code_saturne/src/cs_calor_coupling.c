/* cs_calor_coupling.c: see cs_calor_coupling.h. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "calor.h"
#include "cs_calor_coupling.h"

static struct {
  char *criteria;          /* the zone's selection */
  cs_lnum_t n;             /* its faces */
  cs_lnum_t *faces;        /* their ids */
  calor_client *client;
  calor_domain *domain;
  char boundary[256];      /* the scene's coupled boundary */
  int flux;                /* 1: exchange by flux, 0: Robin */
  int daemon;              /* 1: the flux, with the daemon's exchange */
  double *h, *t_ref, *q, *t_wall;
  double fluid_heat;       /* sum over the steps of the fluid's wall heat, into the solid [J] */
  double solid_heat;       /* sum of Calor's heat_in [J] */
  double window_heat;      /* sub-cycling: heat sent that the solid has not taken yet [J] */
  double solid_dt;         /* sub-cycling: the solid's step (CALOR_SOLID_DT) [s]; 0: every step */
  double solid_energy;     /* sum of Calor's energy_change [J] */
  int rank, ranks;         /* this rank and the run's rank count (1: serial) */
  double calor_seconds;    /* wall time inside calor_step [s] */
  double solve_seconds;    /* of which the daemon's loads and solve (compute_seconds) [s] */
  int steps;
  int last_nt;             /* the time step last advanced; -1 before any */
  int have_wall;           /* t_wall holds the solid's wall temperatures */
  double last_snapshot;    /* simulated time of the last snapshot [s], -1 before any */
} cc;

/* The snapshot's name in the daemon's state folder unless CALOR_SNAPSHOT says. */
#define DEFAULT_SNAPSHOT "calor-code_saturne.h5"

static const char *setting(const char *name, const char *fallback) {
  const char *v = getenv(name);
  return v && *v ? v : fallback;
}

static void fail_domain(const char *what) {
  bft_error(__FILE__, __LINE__, 0, "Calor coupling: %s: %s (field '%s')", what, calor_domain_error_message(cc.domain),
            calor_domain_error_field(cc.domain));
}

static void fail_client(const char *what) {
  bft_error(__FILE__, __LINE__, 0, "Calor coupling: %s: %s (field '%s')", what, calor_client_error_message(cc.client),
            calor_client_error_field(cc.client));
}

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_SCENE: cannot read %s", path);
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  rewind(f);
  char *s = malloc(n + 1);
  s[fread(s, 1, n, f)] = 0;
  fclose(f);
  return s;
}

void cs_calor_coupling_define(const char *zone_criteria) {
  if (cc.criteria && strcmp(cc.criteria, zone_criteria) == 0) return;
  BFT_FREE(cc.criteria);
  BFT_MALLOC(cc.criteria, strlen(zone_criteria) + 1, char);
  strcpy(cc.criteria, zone_criteria);
}

/* Every rank's domain id and boundary name travel as fixed-size text. */
#define NAME_LEN 256

static const cs_real_t *conductivity(double *reference);

/* Connects, creates (or, after a restart of the case, restores) the solid
   and registers the zone's faces. On several ranks, each rank connects on
   its own: rank 0 creates or restores the domain and tells the others its
   id, every rank opens it as its part of a partitioned interface and
   registers its own faces (a rank may hold none of the zone). */
static void start(void) {
  cc.rank = cs_glob_rank_id > 0 ? cs_glob_rank_id : 0;
  cc.ranks = cs_glob_n_ranks > 1 ? cs_glob_n_ranks : 1;
  const char *address = setting("CALOR_ADDRESS", NULL);
  if (!address) bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_ADDRESS is not set (host:port of calor serve)");
  double timeout = atof(setting("CALOR_TIMEOUT", "600"));
  const char *exchange = setting("CALOR_EXCHANGE", "robin");
  if (strcmp(exchange, "robin") != 0 && strcmp(exchange, "flux") != 0 && strcmp(exchange, "daemon") != 0)
    bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_EXCHANGE is `%s`; give robin, flux or daemon", exchange);
  cc.daemon = strcmp(exchange, "daemon") == 0;
  cc.flux = cc.daemon || strcmp(exchange, "flux") == 0;
  if (calor_connect(address, NULL, NULL, timeout, &cc.client) != CALOR_OK) fail_client("connect");

  /* Rank 0's domain id and boundary, for every rank. */
  char names[2 * NAME_LEN] = {0};
  if (cc.rank == 0) {
    const char *snapshot = setting("CALOR_SNAPSHOT", DEFAULT_SNAPSHOT);
    if (cs_restart_present()) {
      if (calor_domain_restore(cc.client, snapshot, CALOR_BACKEND_DEFAULT, CALOR_PRECISION_DEFAULT, &cc.domain) !=
          CALOR_OK)
        fail_client("restore (the case restarts: the solid comes from its snapshot)");
    } else {
      const char *scene_path = setting("CALOR_SCENE", NULL);
      if (!scene_path)
        bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_SCENE is not set (the solid's scene file)");
      char *scene = slurp(scene_path);
      if (calor_domain_create(cc.client, scene, CALOR_BACKEND_DEFAULT, CALOR_PRECISION_DEFAULT, &cc.domain) !=
          CALOR_OK)
        fail_client("create");
      free(scene);
    }
    const char *b = setting("CALOR_BOUNDARY", NULL);
    if (!b) {
      if (calor_domain_boundary_count(cc.domain) == 0)
        bft_error(__FILE__, __LINE__, 0, "Calor coupling: the scene has no `coupled` boundary");
      b = calor_domain_boundary_name(cc.domain, 0);
    }
    if (strlen(b) >= NAME_LEN || strlen(calor_domain_id(cc.domain)) >= NAME_LEN)
      bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_BOUNDARY or the domain id is longer than %d bytes",
                NAME_LEN - 1);
    snprintf(names, NAME_LEN, "%s", calor_domain_id(cc.domain));
    snprintf(names + NAME_LEN, NAME_LEN, "%s", b);
  }
  cs_parall_bcast(0, 2 * NAME_LEN, CS_CHAR, names);
  snprintf(cc.boundary, sizeof cc.boundary, "%s", names + NAME_LEN);
  if (cc.rank > 0 && calor_domain_open(cc.client, names, &cc.domain) != CALOR_OK)
    fail_client("open rank 0's domain");
  if (cc.ranks > 1 && calor_domain_set_part(cc.domain, (uint32_t)cc.rank, (uint32_t)cc.ranks) != CALOR_OK)
    fail_domain("make this rank a part of the interface");
  /* Sub-cycling: the solid steps CALOR_SOLID_DT seconds at a time, taking
     the fluid's fluxes of all its steps in between (docs/code_saturne.md). */
  const char *solid_dt = setting("CALOR_SOLID_DT", NULL);
  if (solid_dt) {
    char *end = NULL;
    double s = strtod(solid_dt, &end);
    if (!cc.flux)
      bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_SOLID_DT sub-cycles flux steps: set CALOR_EXCHANGE=flux");
    if (end == solid_dt || *end || calor_domain_set_solid_dt(cc.domain, s) != CALOR_OK)
      bft_error(__FILE__, __LINE__, 0, "Calor coupling: CALOR_SOLID_DT is `%s`; give a step >= dt [s]", solid_dt);
    cc.solid_dt = s;
  }

  const cs_mesh_t *m = cs_glob_mesh;
  const cs_mesh_quantities_t *mq = cs_glob_mesh_quantities;
  BFT_MALLOC(cc.faces, m->n_b_faces + 1, cs_lnum_t);
  cs_selector_get_b_face_list(cc.criteria, &cc.n, cc.faces);
  cs_gnum_t total = (cs_gnum_t)cc.n;
  cs_parall_counter(&total, 1);
  if (total == 0) bft_error(__FILE__, __LINE__, 0, "Calor coupling: the zone `%s` has no boundary faces", cc.criteria);
  /* A rank without faces of the zone sends empty arrays (never NULL). */
  double *centres, *areas;
  BFT_MALLOC(centres, 3 * cc.n + 3, double);
  BFT_MALLOC(areas, cc.n + 1, double);
  for (cs_lnum_t i = 0; i < cc.n; ++i) {
    cs_lnum_t f = cc.faces[i];
    for (int k = 0; k < 3; ++k) centres[3 * i + k] = mq->b_face_cog[3 * f + k];
    areas[i] = mq->b_face_surf[f];
  }
  /* The daemon's exchange: the zone's mean near-wall conductance lambda / d
     as the fluid's h until the daemon has measured it (an upper bound of
     the fluid's response: stable), the same on every rank. */
  if (cc.daemon) {
    double lambda_ref, sums[2] = {0.0, 0.0};
    const cs_real_t *lambda = conductivity(&lambda_ref);
    for (cs_lnum_t i = 0; i < cc.n; ++i) {
      cs_lnum_t f = cc.faces[i], c = m->b_face_cells[f];
      sums[0] += (lambda ? lambda[c] : lambda_ref) / mq->b_dist[f] * areas[i];
      sums[1] += areas[i];
    }
    cs_parall_sum(2, CS_DOUBLE, sums);
    if (calor_domain_set_exchange(cc.domain, CALOR_EXCHANGE_ROBIN, sums[0] / sums[1]) != CALOR_OK)
      fail_domain("ask for the daemon's exchange");
  }
  calor_interface_quality q;
  if (calor_register_interface(cc.domain, cc.boundary, centres, areas, cc.n, 0.0, 0, &q) != CALOR_OK)
    fail_domain("register the zone's faces");
  /* bft_printf writes rank 0's listing: the whole interface's report, and
     how the faces lie over the ranks. */
  cs_lnum_t fewest = cc.n, most = cc.n;
  cs_parall_counter_max(&most, 1);
  fewest = -fewest;
  cs_parall_counter_max(&fewest, 1);
  bft_printf("Calor coupling: zone `%s` (%llu faces) on boundary `%s` of domain %s: area mismatch %.3g, "
             "largest distance %.3g m, %s exchange\n",
             cc.criteria, (unsigned long long)total, cc.boundary, calor_domain_id(cc.domain), q.area_mismatch,
             q.max_distance, cc.daemon ? "the daemon's" : cc.flux ? "flux" : "Robin");
  if (cc.ranks > 1)
    bft_printf("Calor coupling: %d ranks, each its own part of the interface (%u parts): %ld to %ld faces a rank\n",
               cc.ranks, q.parts, (long)-fewest, (long)most);
  BFT_FREE(centres);
  BFT_FREE(areas);
  BFT_MALLOC(cc.h, cc.n + 1, double);
  BFT_MALLOC(cc.t_ref, cc.n + 1, double);
  BFT_MALLOC(cc.q, cc.n + 1, double);
  BFT_MALLOC(cc.t_wall, cc.n + 1, double);
  cc.last_nt = -1;
  cc.last_snapshot = -1.0;
}

/* The fluid's thermal conductivity [W/(m K)]: its field when it varies
   (diffusivity_id >= 0; NULL returned otherwise) and its reference value. */
static const cs_real_t *conductivity(double *reference) {
  const cs_field_t *t = CS_F_(t);
  int id = cs_field_get_key_int(t, cs_field_key_id("diffusivity_id"));
  *reference = cs_field_get_key_double(t, cs_field_key_id("diffusivity_ref"));
  return id >= 0 ? cs_field_by_id(id)->val : NULL;
}

void cs_calor_coupling_boundary_conditions(int nvar, int bc_type[], int icodcl[], cs_real_t rcodcl[]) {
  CS_UNUSED(bc_type);
  if (!cc.criteria) return;
  if (!cc.client) start();
  const cs_mesh_t *m = cs_glob_mesh;
  const cs_mesh_quantities_t *mq = cs_glob_mesh_quantities;
  const cs_lnum_t nb = m->n_b_faces;
  const cs_field_t *t = CS_F_(t);
  const int ivar = cs_field_get_key_int(t, cs_field_key_id("variable_id")) - 1;
  const double dt = cs_glob_time_step->dt_ref;

  /* The fluid's side: near-wall temperature and h = lambda / d, or the flux. */
  double lambda_ref;
  const cs_real_t *lambda = conductivity(&lambda_ref);
  for (cs_lnum_t i = 0; i < cc.n; ++i) {
    cs_lnum_t f = cc.faces[i], c = m->b_face_cells[f];
    cc.h[i] = (lambda ? lambda[c] : lambda_ref) / mq->b_dist[f];
    cc.t_ref[i] = t->val[c];
  }
  if (cc.flux) {
    /* cs_post_boundary_flux: W/m^2, negative when heat enters the fluid. */
    cs_post_boundary_flux(t->name, cc.n, cc.faces, cc.q);
  }
  calor_load load = {cc.boundary, cc.flux ? CALOR_LOAD_FLUX : CALOR_LOAD_ROBIN, (size_t)cc.n, cc.q, cc.h, cc.t_ref,
                     cc.t_wall, NULL};
  calor_step_result r;
  const int nt = cs_glob_time_step->nt_cur;
  const int advance = nt > cc.last_nt && nt > cs_glob_time_step->nt_prev;
  if (!advance && !cc.have_wall) {
    /* A call before the first time step (code_saturne initialises its
       boundary coefficients): the solid's wall temperatures as they are,
       read without a step. */
    if (calor_read_wall_temperatures(cc.domain, cc.boundary, cc.t_wall, (size_t)cc.n, NULL) != CALOR_OK)
      fail_domain("read the wall temperatures");
  } else if (advance) {
    double t0 = cs_timer_wtime();
    if (calor_step(cc.domain, dt, &load, 1, NULL, &r) != CALOR_OK) fail_domain("step");
    cc.calor_seconds += cs_timer_wtime() - t0;
    cc.solve_seconds += r.compute_seconds;
    cc.solid_heat += r.heat_in;
    if (calor_step_window_heat(cc.domain, &cc.window_heat) != CALOR_OK) fail_domain("window heat");
    cc.solid_energy += r.energy_change;
    cc.steps++;
    cc.last_nt = nt;
  }
  cc.have_wall = 1;
  /* The wall temperatures as this step's Dirichlet condition. */
  for (cs_lnum_t i = 0; i < cc.n; ++i) {
    cs_lnum_t f = cc.faces[i];
    icodcl[ivar * nb + f] = 5;
    rcodcl[ivar * nb + f] = cc.t_wall[i];
    if (advance) {
      /* The heat the fluid gives the wall over the step, as the solid took it. */
      double q = cc.flux ? cc.q[i] : cc.h[i] * (cc.t_ref[i] - cc.t_wall[i]);
      cc.fluid_heat += q * mq->b_face_surf[f] * dt;
    }
  }
  CS_UNUSED(nvar);
}

/* The daemon's snapshot of the whole solid, taken by rank 0 (every part's
   step is applied once rank 0's step has answered). */
static void snapshot(void) {
  if (cc.last_snapshot == cs_glob_time_step->t_cur) return;
  cc.last_snapshot = cs_glob_time_step->t_cur;
  if (cc.rank > 0) return;
  const char *name = setting("CALOR_SNAPSHOT", DEFAULT_SNAPSHOT);
  double time = 0;
  if (calor_snapshot(cc.domain, name, &time, NULL) != CALOR_OK) fail_domain("snapshot");
  bft_printf("Calor coupling: snapshot %s at t = %.9g s\n", name, time);
}

void cs_calor_coupling_extra_operations(void) {
  if (!cc.domain) return;
  if (cs_restart_checkpoint_required(cs_glob_time_step)) snapshot();
}

void cs_calor_coupling_finalize(void) {
  if (!cc.domain) return;
  snapshot();
  int n = cc.steps ? cc.steps : 1;
  /* The heat the fluid gave is every rank's faces'; the time in calor_step
     the slowest rank's (the step is collective: every rank waits for the
     last). The solid's figures are the whole domain's on every rank. */
  cs_parall_sum(1, CS_DOUBLE, &cc.fluid_heat);
  cs_parall_max(1, CS_DOUBLE, &cc.calor_seconds);
  bft_printf("Calor coupling: %d steps, %.6f s in calor_step (%.3f ms a step, of which the solid's solve %.3f ms); "
             "solid heat in %.9g J, its energy change %.9g J; heat the fluid gave the wall %.9g J\n",
             cc.steps, cc.calor_seconds, 1e3 * cc.calor_seconds / n, 1e3 * cc.solve_seconds / n, cc.solid_heat,
             cc.solid_energy, cc.fluid_heat);
  if (cc.solid_dt > 0)
    bft_printf("Calor coupling: the solid sub-cycled at %g s; %.9g J sent still in its open window\n", cc.solid_dt,
               cc.window_heat);
  /* The solid lives on in its snapshot; the daemon's copy is freed, by rank
     0 once every rank is done with it. */
#if defined(HAVE_MPI)
  if (cc.ranks > 1) MPI_Barrier(cs_glob_mpi_comm);
#endif
  if (cc.rank == 0 && calor_domain_delete(cc.domain, NULL) != CALOR_OK) fail_domain("delete");
  calor_domain_free(cc.domain);
  calor_client_free(cc.client);
  cc.domain = NULL;
  cc.client = NULL;
  BFT_FREE(cc.faces);
  BFT_FREE(cc.h);
  BFT_FREE(cc.t_ref);
  BFT_FREE(cc.q);
  BFT_FREE(cc.t_wall);
}
