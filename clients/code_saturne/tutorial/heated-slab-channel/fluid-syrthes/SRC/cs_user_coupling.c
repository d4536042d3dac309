/* The reference coupling: the wall over the slab (group "3") coupled to the
   SYRTHES case SOLID, as code_saturne couples conjugate heat transfer. */
#include "cs_headers.h"

BEGIN_C_DECLS

void cs_user_syrthes_coupling(void) {
  /* SYRTHES case, boundary faces, no volume coupling, no 2D projection,
     matching meshes expected (tolerance 0.1 of a cell), verbosity 1, no
     visualisation of the coupled faces. */
  cs_syr_coupling_define("SOLID", "3", NULL, ' ', false, 0.1f, 1, 0);
}

END_C_DECLS
