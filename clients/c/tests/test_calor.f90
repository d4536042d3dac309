! The Fortran module against a real daemon, its error paths included.
!   test_calor_f90 ADDR
program test_calor_f90
  use, intrinsic :: iso_c_binding
  use calor
  implicit none
  type(calor_client_t) :: client, bad
  type(calor_domain_t) :: d
  type(calor_domain_info_t) :: info
  type(calor_step_result_t) :: r
  character(len=256) :: addr
  character(len=:), allocatable :: scene
  real(c_double), allocatable :: points(:, :), normals(:, :), areas(:), t(:)
  real(c_double), allocatable, target :: q(:), tw(:), tw_short(:), h(:), tg(:), seen(:)
  real(c_double) :: t_read
  real(c_double) :: values(1)
  integer(c_size_t) :: n
  integer :: status, checks
  checks = 0
  call get_command_argument(1, addr)
  scene = '[numerics]' // new_line('a') // 'spacing = 0.01' // new_line('a') // 'backend = "cpu"' // new_line('a') // &
    'precision = "f64"' // new_line('a') // '[[material]]' // new_line('a') // 'name = "steel"' // new_line('a') // &
    'density = 7800.0' // new_line('a') // 'specific_heat = 500.0' // new_line('a') // 'conductivity = 20.0' // &
    new_line('a') // '[[body]]' // new_line('a') // 'name = "wall"' // new_line('a') // 'material = "steel"' // &
    new_line('a') // 'initial_temperature = 300.0' // new_line('a') // &
    'shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.1, 0.05, 0.05] }' // new_line('a') // &
    '[[boundary]]' // new_line('a') // 'name = "wet"' // new_line('a') // 'body = "wall"' // new_line('a') // &
    'faces = ["x+"]' // new_line('a') // 'type = "coupled"' // new_line('a') // '[[probe]]' // new_line('a') // &
    'name = "axis"' // new_line('a') // 'points = [[0.05, 0.025, 0.025]]' // new_line('a')

  call calor_connect(bad, "127.0.0.1:1", status, timeout=5.0_c_double)
  call check(status == CALOR_UNAVAILABLE, 'a dead port: ' // calor_error_message(bad))
  call calor_free(bad)
  call calor_connect(client, trim(addr), status, timeout=30.0_c_double)
  call check(status == CALOR_OK, 'connect: ' // calor_error_message(client))
  call calor_domain_create(client, '[numerics]' // new_line('a') // 'spacing = -1.0', d, status)
  call check(status == CALOR_INVALID_ARGUMENT, 'a bad scene')
  call check(index(calor_error_field(client), 'scene_toml') > 0, 'its field: ' // calor_error_field(client))
  call calor_domain_create(client, scene, d, status)
  call check(status == CALOR_OK, 'create: ' // calor_error_message(client))
  call calor_domain_get_info(d, info, status)
  call check(status == CALOR_OK .and. info%particles == 250, 'info')

  call calor_boundary_elements(d, 'wet', n, status)
  call check(status == CALOR_OK .and. n == 25, 'elements')
  allocate(points(3, n), normals(3, n), areas(n), q(n), tw(n), tw_short(n - 1), h(n), tg(n))
  call calor_read_boundary(d, 'wet', points, normals, areas, status)
  call check(status == CALOR_OK, 'read boundary: ' // calor_error_message(d))
  call calor_register_interface(d, 'wet', points(:, 1:n - 1), areas, status)
  call check(status == CALOR_INVALID_ARGUMENT .and. calor_error_field(d) == 'centres', 'a (3, n-1) centres array')
  call check(index(calor_error_message(d), 'centres') > 0, 'its message: ' // calor_error_message(d))
  call calor_register_interface(d, 'wet', points, areas, status)
  call check(status == CALOR_OK .and. len(calor_error_message(d)) == 0, 'register: ' // calor_error_message(d))

  q = 1.0d4
  call calor_step_flux(d, 'wet', 0.5_c_double, q, tw, status, result=r)
  call check(status == CALOR_OK .and. r%time == 0.5d0 .and. all(tw > 300d0), 'a flux step: ' // calor_error_message(d))
  call calor_step_flux(d, 'wet', 0.5_c_double, q, tw_short, status)
  call check(status == CALOR_INVALID_ARGUMENT .and. calor_error_field(d) == 'loads%t_wall', 'a short t_wall')
  q(4) = ieee_nan()
  call calor_step_flux(d, 'wet', 0.5_c_double, q, tw, status)
  call check(status == CALOR_INVALID_ARGUMENT .and. index(calor_error_field(d), 'q') > 0, 'NaN: ' // calor_error_field(d))
  q(4) = 1.0d4
  h = 50d0
  tg = 500d0
  call calor_step_robin(d, 'wet', 0.5_c_double, h, tg, tw, status, tentative=.true., result=r)
  call check(status == CALOR_OK .and. r%tentative == 1, 'a tentative Robin step')
  call calor_step_flux(d, 'wet', 0.5_c_double, q, tw, status)
  call check(status == CALOR_FAILED_PRECONDITION, 'a plain step while one is pending')
  call calor_commit(d, status)
  call check(status == CALOR_OK, 'commit')
  call calor_rollback(d, status)
  call check(status == CALOR_OK, 'a rollback with nothing pending: back to the committed state, which it is')
  call calor_commit(d, status)
  call check(status == CALOR_OK, 'a commit retried after the applied one answers as it did')
  call calor_step(d, 0.5_c_double, [calor_mixed('wet', q, h, tg, tw)], status, result=r)
  call check(status == CALOR_OK .and. r%time == 1.5d0, 'a mixed step through calor_step')
  call calor_commit(d, status)
  call check(status == CALOR_FAILED_PRECONDITION, 'nothing to commit after a plain step')
  allocate(seen(n))
  call calor_read_wall_temperatures(d, 'wet', seen, status, time=t_read)
  call check(status == CALOR_OK .and. all(seen == tw) .and. t_read == 1.5d0, 'wall temperatures read without a step')
  call calor_read_wall_temperatures(d, 'wet', tw_short, status)
  call check(status == CALOR_INVALID_ARGUMENT .and. calor_error_field(d) == 'faces', 'a short t_wall read')
  ! Radiation: a net radiative flux (h here, 50 W/m^2) is in the step's
  ! radiative heat; an irradiation is refused, as the scene gives this wall
  ! no emissivity.
  call calor_step(d, 0.5_c_double, [calor_radiative_flux('wet', q, h, tg, h, tw)], status, tentative=.true., result=r)
  call check(status == CALOR_OK .and. r%radiative_heat > 0d0, 'a radiative flux step')
  call calor_rollback(d, status)
  call check(status == CALOR_OK, 'rolled back')
  call calor_step(d, 0.5_c_double, [calor_irradiation('wet', q, h, tg, h, tw)], status)
  call check(status == CALOR_INVALID_ARGUMENT .and. calor_error_field(d) == 'loads[0].irradiation', &
             'an irradiation without an emissivity: ' // calor_error_field(d))

  allocate(t(info%particles))
  call calor_read_temperature(d, t, status)
  call check(status == CALOR_OK .and. maxval(t) > 300d0, 'read the field')
  t = 400d0
  call calor_write_temperature(d, t, status)
  call check(status == CALOR_OK, 'write the field')
  call calor_write_temperature(d, t(1:10), status)
  call check(status == CALOR_INVALID_ARGUMENT, 'a short field')
  call calor_read_probe(d, 'axis', values, status)
  call check(status == CALOR_OK .and. abs(values(1) - 400d0) < 1d-9, 'the probe reads the written field')
  call calor_read_probe(d, 'nowhere', values, status)
  call check(status == CALOR_NOT_FOUND, 'an unknown probe')
  call calor_domain_delete(d, status)
  call check(status == CALOR_OK, 'delete')
  call calor_commit(d, status)
  call check(status == CALOR_NOT_FOUND, 'a deleted domain')
  call calor_free(d)
  call calor_free(client)
  write(*, '(a, i0, a)') 'calor Fortran module: ', checks, ' checks passed'

contains

  subroutine check(ok, what)
    logical, intent(in) :: ok
    character(len=*), intent(in) :: what
    checks = checks + 1
    if (.not. ok) then
      write(*, '(a, i0, a, a)') 'check ', checks, ' failed: ', what
      error stop 1
    end if
  end subroutine

  function ieee_nan() result(x)
    use, intrinsic :: ieee_arithmetic
    real(c_double) :: x
    x = ieee_value(x, ieee_quiet_nan)
  end function

end program
