/* Every step: the heat through the wall over the slab (group "3") into the
   air, appended to heat.csv (time, W); at the end, the wall's temperature
   and heat flux along x into interface.csv (x, T [K], q [W/m^2] into the
   air). With Calor, the coupling's checkpoints and its closing figures.
   On several ranks, the heat is summed over the ranks and the wall's faces
   gathered on rank 0, which writes both files. */
#include <string.h>

#include "cs_headers.h"
#ifdef COUPLE_CALOR
#include "cs_calor_coupling.h"
#endif

BEGIN_C_DECLS

static cs_lnum_t n_wall = 0, *wall = NULL;
static cs_real_t *flux = NULL;

static void select_wall(void) {
  if (wall) return;
  BFT_MALLOC(wall, cs_glob_mesh->n_b_faces, cs_lnum_t);
  cs_selector_get_b_face_list("3", &n_wall, wall);
  BFT_MALLOC(flux, n_wall, cs_real_t);
}

void cs_user_extra_operations_initialize(cs_domain_t *domain) {
  CS_UNUSED(domain);
  select_wall();
  if (cs_glob_rank_id <= 0) { /* every run writes into a fresh folder */
    FILE *f = fopen("heat.csv", "w");
    fprintf(f, "time,heat_into_air\n");
    fclose(f);
  }
}

void cs_user_extra_operations(cs_domain_t *domain) {
  CS_UNUSED(domain);
  const cs_mesh_quantities_t *mq = cs_glob_mesh_quantities;
  cs_post_boundary_flux(CS_F_(t)->name, n_wall, wall, flux);
  double heat = 0.0;
  for (cs_lnum_t i = 0; i < n_wall; ++i) heat -= flux[i] * mq->b_face_surf[wall[i]]; /* into the air */
  cs_parall_sum(1, CS_DOUBLE, &heat);
  if (cs_glob_rank_id <= 0) {
    FILE *f = fopen("heat.csv", "a");
    fprintf(f, "%.17g,%.17g\n", cs_glob_time_step->t_cur, heat);
    fclose(f);
  }
#ifdef COUPLE_CALOR
  cs_calor_coupling_extra_operations();
#endif
}

void cs_user_extra_operations_finalize(cs_domain_t *domain) {
  CS_UNUSED(domain);
  const cs_mesh_t *m = cs_glob_mesh;
  const cs_mesh_quantities_t *mq = cs_glob_mesh_quantities;
  const cs_field_t *t = CS_F_(t);
  cs_post_boundary_flux(t->name, n_wall, wall, flux);
  /* Five values a face (x, y, z, T, q), rank by rank onto every rank. */
  cs_real_t *mine, *all;
  cs_gnum_t n_all = (cs_gnum_t)n_wall;
  cs_parall_counter(&n_all, 1);
  BFT_MALLOC(mine, 5 * n_wall + 1, cs_real_t);
  BFT_MALLOC(all, 5 * n_all + 1, cs_real_t);
  for (cs_lnum_t i = 0; i < n_wall; ++i) {
    cs_lnum_t w = wall[i];
    for (int k = 0; k < 3; ++k) mine[5 * i + k] = mq->b_face_cog[3 * w + k];
    /* The face's temperature from the boundary condition's coefficients. */
    mine[5 * i + 3] = t->bc_coeffs->a[w] + t->bc_coeffs->b[w] * t->val[m->b_face_cells[w]];
    mine[5 * i + 4] = -flux[i];
  }
  if (cs_glob_n_ranks > 1)
    cs_parall_allgather_r(5 * n_wall, 5 * (int)n_all, mine, all);
  else
    memcpy(all, mine, 5 * n_wall * sizeof(cs_real_t));
  if (cs_glob_rank_id <= 0) {
    FILE *f = fopen("interface.csv", "w");
    fprintf(f, "x,y,z,T,q\n");
    for (cs_gnum_t i = 0; i < n_all; ++i)
      fprintf(f, "%.17g,%.17g,%.17g,%.17g,%.17g\n", all[5 * i], all[5 * i + 1], all[5 * i + 2], all[5 * i + 3],
              all[5 * i + 4]);
    fclose(f);
  }
  BFT_FREE(mine);
  BFT_FREE(all);
#ifdef COUPLE_CALOR
  cs_calor_coupling_finalize();
#endif
  BFT_FREE(wall);
  BFT_FREE(flux);
}

END_C_DECLS
