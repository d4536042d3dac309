/* Air at rest temperature 300 K, moving at the inlet velocity. */
#include "cs_headers.h"

BEGIN_C_DECLS

void cs_user_initialization(cs_domain_t *domain) {
  CS_UNUSED(domain);
  if (cs_restart_present()) return;
  const cs_lnum_t n = cs_glob_mesh->n_cells;
  cs_real_3_t *u = (cs_real_3_t *)CS_F_(vel)->val;
  for (cs_lnum_t c = 0; c < n; ++c) {
    CS_F_(t)->val[c] = 300.0;
    u[c][0] = 0.1;
    u[c][1] = u[c][2] = 0.0;
  }
}

END_C_DECLS
