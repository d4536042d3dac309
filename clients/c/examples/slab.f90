! The C example in Fortran (module calor).
!   slab_f90 ADDR SCENE
program slab
  use, intrinsic :: iso_c_binding
  use calor
  implicit none
  type(calor_client_t) :: client
  type(calor_domain_t) :: domain
  type(calor_step_result_t) :: r
  type(calor_interface_quality_t) :: q
  type(calor_acceleration_t) :: acc
  type(calor_convergence_t) :: cv
  character(len=256) :: addr, path
  character(len=:), allocatable :: scene
  real(c_double), allocatable :: points(:, :), normals(:, :), areas(:), h(:), t_gas(:), t_wall(:), h_solid(:), t_next(:)
  real(c_double), allocatable :: qf(:), tx(:)
  integer(c_size_t) :: n
  integer :: status, k, s, unit, size_bytes, iterations(2)
  real(c_double) :: heat

  call get_command_argument(1, addr)
  call get_command_argument(2, path)
  open(newunit=unit, file=trim(path), access="stream", form="unformatted", status="old")
  inquire(unit=unit, size=size_bytes)
  allocate(character(len=size_bytes) :: scene)
  read(unit) scene
  close(unit)

  call calor_connect(client, trim(addr), status, timeout=60.0_c_double)
  call check(status, calor_error_message(client))
  ! The flow code's trace context travels with the calls (a daemon with
  ! --otlp puts its spans under this parent span).
  call calor_set_trace_context(client, "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01", status)
  call check(status, calor_error_message(client))
  call calor_domain_create(client, scene, domain, status)
  call check(status, calor_error_message(client))
  call calor_boundary_elements(domain, "wall", n, status)
  call check(status, calor_error_message(domain))
  allocate(points(3, n), normals(3, n), areas(n), h(n), t_gas(n), t_wall(n))
  call calor_read_boundary(domain, "wall", points, normals, areas, status)
  call check(status, calor_error_message(domain))
  call calor_register_interface(domain, "wall", points, areas, status, quality=q)
  call check(status, calor_error_message(domain))
  h = 100.0_c_double
  t_gas = 400.0_c_double
  heat = 0.0_c_double
  do k = 1, 20
    call calor_step_robin(domain, "wall", 1.0_c_double, h, t_gas, t_wall, status, result=r)
    call check(status, calor_error_message(domain))
    heat = heat + r%heat_in
  end do
  ! The solid's conductance for a next step (a tentative one, rolled back).
  allocate(h_solid(n), t_next(n))
  call calor_domain_set_response(domain, .true., status)
  call check(status, calor_error_message(domain))
  call calor_step_robin(domain, "wall", 1.0_c_double, h, t_gas, t_next, status, tentative=.true.)
  call check(status, calor_error_message(domain))
  call calor_step_h_solid(domain, "wall", h_solid, status)
  call check(status, calor_error_message(domain))
  call calor_rollback(domain, status)
  call check(status, calor_error_message(domain))
  ! A flow code far stiffer than the wall, accelerated by the daemon.
  acc%method = CALOR_ACCELERATION_IQN_ILS
  acc%relaxation = 0.1_c_double
  acc%max_residual = 1e-6_c_double
  call calor_domain_set_acceleration(domain, acc, status)
  call check(status, calor_error_message(domain))
  call calor_domain_set_exchange(domain, CALOR_EXCHANGE_ROBIN, 0.0_c_double, status)
  call check(status, calor_error_message(domain))
  call calor_register_interface(domain, "wall", points, areas, status)
  call check(status, calor_error_message(domain))
  allocate(qf(n), tx(n))
  call calor_read_wall_temperatures(domain, "wall", tx, status)
  call check(status, calor_error_message(domain))
  do s = 1, 2
    cv%converged = 0
    do k = 1, 30
      qf = 2e5_c_double * (600.0_c_double - tx)
      call calor_step_flux(domain, "wall", 1.0_c_double, qf, tx, status, tentative=.true.)
      call check(status, calor_error_message(domain))
      call calor_step_convergence(domain, cv, status, interface="wall")
      call check(status, calor_error_message(domain))
      if (cv%converged /= 0) exit
    end do
    iterations(s) = int(cv%iteration)
    call calor_commit(domain, status)
    call check(status, calor_error_message(domain))
  end do
  ! The coefficient the last step answered: the flow's conductance.
  call calor_step_exchange_h(domain, "wall", tx, status)
  call check(status, calor_error_message(domain))
  write(*, "(a, f0.1, a, i0, a, f0.6, a, f0.6, a, f0.3, a, i0, a, i0, a, f0.1, a, es9.2)") "t = ", r%time, &
    " s, faces = ", n, ", mean wall temperature = ", sum(t_wall * areas) / q%solid_area, " K, heat in = ", heat, &
    " J, solid conductance = ", sum(h_solid * areas) / q%solid_area, " W/(m2 K), accelerated iterations = ", &
    iterations(1), "+", iterations(2), ", exchange coefficient = ", sum(tx * areas) / q%solid_area, &
    " W/(m2 K), energy error = ", r%total_error
  call calor_domain_delete(domain, status)
  call check(status, calor_error_message(domain))
  call calor_free(domain)
  call calor_free(client)

contains

  subroutine check(status, message)
    integer, intent(in) :: status
    character(len=*), intent(in) :: message
    if (status /= CALOR_OK) then
      write(*, "(a, i0, a, a)") "calor error ", status, ": ", message
      error stop 1
    end if
  end subroutine

end program
