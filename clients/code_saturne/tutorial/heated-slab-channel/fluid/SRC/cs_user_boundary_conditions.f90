! The boundary conditions are set in C (cs_user_boundary_conditions.c); this
! empty Fortran routine takes the place of code_saturne's default one, which
! stops a case that has no GUI setup.
subroutine cs_f_user_boundary_conditions(nvar, nscal, icodcl, itrifb, itypfb, izfppp, dt, rcodcl)
  implicit none
  integer nvar, nscal
  integer icodcl(*), itrifb(*), itypfb(*), izfppp(*)
  double precision dt(*), rcodcl(*)
end subroutine cs_f_user_boundary_conditions
