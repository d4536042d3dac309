/* The air channel: laminar, incompressible, a temperature scalar; constant
   properties and time step. The conductivity is set in usipsu
   (cs_user_parameters.f90, made by Allrun from code_saturne's reference). */
#include <stdlib.h>

#include "cs_headers.h"

BEGIN_C_DECLS

void cs_user_model(void) {
  cs_get_glob_turb_model()->iturb = CS_TURB_NONE;
  cs_get_glob_thermal_model()->itherm = CS_THERMAL_MODEL_TEMPERATURE;
  cs_get_glob_thermal_model()->itpscl = 1; /* Kelvin */
}

void cs_user_parameters(cs_domain_t *domain) {
  cs_fluid_properties_t *fp = cs_get_glob_fluid_properties();
  fp->ro0 = 1.2;      /* density [kg/m^3] */
  fp->viscl0 = 1.8e-5; /* dynamic viscosity [Pa s] */
  fp->cp0 = 1005.0;    /* specific heat [J/(kg K)] */
  fp->t0 = 300.0;      /* reference temperature [K] */
  fp->p0 = 101325.0;
  cs_get_glob_time_step_options()->idtvar = 0; /* constant time step */
  const char *dt = getenv("CS_DT"), *nt = getenv("CS_NT");
  domain->time_step->dt_ref = dt ? atof(dt) : 0.02; /* [s] */
  domain->time_step->nt_max = nt ? atoi(nt) : 1000;
}

END_C_DECLS
