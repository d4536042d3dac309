/* The channel's boundaries (mesh.py's groups): 1 inlet (0.1 m/s, 300 K),
   2 outlet, 3 the wall over the slab (its temperature from Calor, or from
   SYRTHES through code_saturne's coupling), 4 the top wall (insulated),
   5 the sides (symmetry). */
#include "cs_headers.h"
#ifdef COUPLE_CALOR
#include "cs_calor_coupling.h"
#endif

BEGIN_C_DECLS

static void each(const char *group, void (*f)(cs_lnum_t, void *), void *ctx) {
  cs_lnum_t n = 0, *ids = NULL;
  BFT_MALLOC(ids, cs_glob_mesh->n_b_faces, cs_lnum_t);
  cs_selector_get_b_face_list(group, &n, ids);
  for (cs_lnum_t i = 0; i < n; ++i) f(ids[i], ctx);
  BFT_FREE(ids);
}

typedef struct {
  int *bc_type, *icodcl;
  cs_real_t *rcodcl;
  int iu, it;
  cs_lnum_t nb;
} bc_t;

static void inlet(cs_lnum_t f, void *p) {
  bc_t *b = p;
  b->bc_type[f] = CS_INLET;
  for (int k = 0; k < 3; ++k) {
    b->icodcl[(b->iu + k) * b->nb + f] = 1;
    b->rcodcl[(b->iu + k) * b->nb + f] = k == 0 ? 0.1 : 0.0;
  }
  b->icodcl[b->it * b->nb + f] = 1;
  b->rcodcl[b->it * b->nb + f] = 300.0;
}
static void outlet(cs_lnum_t f, void *p) { ((bc_t *)p)->bc_type[f] = CS_OUTLET; }
static void wall(cs_lnum_t f, void *p) { ((bc_t *)p)->bc_type[f] = CS_SMOOTHWALL; }
static void symmetry(cs_lnum_t f, void *p) { ((bc_t *)p)->bc_type[f] = CS_SYMMETRY; }

void cs_user_boundary_conditions(int nvar, int bc_type[], int icodcl[], cs_real_t rcodcl[]) {
  const int key = cs_field_key_id("variable_id");
  bc_t b = {bc_type, icodcl, rcodcl, cs_field_get_key_int(CS_F_(vel), key) - 1,
            cs_field_get_key_int(CS_F_(t), key) - 1, cs_glob_mesh->n_b_faces};
  each("1", inlet, &b);
  each("2", outlet, &b);
  each("3", wall, &b);
  each("4", wall, &b); /* a wall with no thermal condition is insulated */
  each("5", symmetry, &b);
#ifdef COUPLE_CALOR
  cs_calor_coupling_define("3");
  cs_calor_coupling_boundary_conditions(nvar, bc_type, icodcl, rcodcl);
#else
  CS_UNUSED(nvar);
#endif
}

END_C_DECLS
