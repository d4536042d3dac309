! calor.f90: the Fortran 2008 module `calor` over calor.h (iso_c_binding).
!
! Compile this file with your program (CMake: link Calor::fortran; make:
! gfortran -c $(pkg-config --variable=fortran_module calor)) and link
! -lcalor_client. Every procedure takes an integer `status` argument last:
! CALOR_OK (0) or the gRPC status code of calor.h. After a failure,
! calor_error_message(handle) and calor_error_field(handle) tell why.
! Arrays are assumed-shape real(c_double); 3-vectors are columns of a
! (3, n) array. Units are SI as in calor.h. Handles are derived types: free
! them with calor_free.
!
!   type(calor_client_t) :: c
!   type(calor_domain_t) :: d
!   call calor_connect(c, "127.0.0.1:50051", status)
!   call calor_domain_create(c, scene, d, status)
!   call calor_register_interface(d, "wall", centres, areas, status)
!   call calor_step_robin(d, "wall", dt, h, t_gas, t_wall, status)
module calor
  use, intrinsic :: iso_c_binding
  implicit none
  private

  integer, parameter, public :: CALOR_OK = 0, CALOR_INVALID_ARGUMENT = 3, CALOR_DEADLINE_EXCEEDED = 4, &
                                CALOR_NOT_FOUND = 5, CALOR_FAILED_PRECONDITION = 9, CALOR_ABORTED = 10, &
                                CALOR_INTERNAL = 13, CALOR_UNAVAILABLE = 14, CALOR_UNAUTHENTICATED = 16
  integer, parameter, public :: CALOR_BACKEND_DEFAULT = 0, CALOR_BACKEND_CPU = 1, CALOR_BACKEND_GPU = 2
  integer, parameter, public :: CALOR_PRECISION_DEFAULT = 0, CALOR_PRECISION_F32 = 1, CALOR_PRECISION_F64 = 2
  integer(c_int), parameter :: LOAD_FLUX = 1, LOAD_ROBIN = 2, LOAD_MIXED = 3, LOAD_RADIATIVE_FLUX = 4, &
                                LOAD_IRRADIATION = 5

  type, public :: calor_client_t
    type(c_ptr) :: ptr = c_null_ptr
  end type
  type, public :: calor_domain_t
    type(c_ptr) :: ptr = c_null_ptr
  end type

  ! calor_step_result of calor.h.
  type, public, bind(c) :: calor_step_result_t
    real(c_double) :: time
    integer(c_int64_t) :: substeps, cg_iterations
    real(c_double) :: heat_in, interface_heat, energy_change, step_error, total_error
    integer(c_int) :: tentative, replayed
    real(c_double) :: committed_time
    integer(c_int64_t) :: committed_steps
    real(c_double) :: compute_seconds, server_seconds
    integer(c_int) :: attempts
    real(c_double) :: radiative_heat
  end type

  ! calor_exchange_method of calor.h.
  integer, parameter, public :: CALOR_EXCHANGE_FLUX = 0, CALOR_EXCHANGE_ROBIN = 1

  ! calor_acceleration of calor.h; the defaults select the daemon's.
  integer, parameter, public :: CALOR_ACCELERATION_NONE = 0, CALOR_ACCELERATION_CONSTANT = 1, &
                                CALOR_ACCELERATION_AITKEN = 2, CALOR_ACCELERATION_IQN_ILS = 3
  type, public, bind(c) :: calor_acceleration_t
    integer(c_int) :: method = 0
    real(c_double) :: relaxation = 0, max_residual = 0, relative_residual = 0
    integer(c_int) :: reuse_steps = -1
    real(c_double) :: filter = 0
    integer(c_int32_t) :: max_columns = 0
  end type

  ! calor_convergence of calor.h.
  type, public, bind(c) :: calor_convergence_t
    real(c_double) :: residual, relative_residual
    integer(c_int) :: converged
    integer(c_int32_t) :: iteration
  end type

  ! calor_domain_info of calor.h.
  type, public, bind(c) :: calor_domain_info_t
    integer(c_int64_t) :: particles
    real(c_double) :: stable_dt, time_step
    integer(c_int64_t) :: memory_bytes, host_memory_bytes
    integer(c_int) :: backend, precision
    real(c_double) :: time
    integer(c_int64_t) :: steps
    integer(c_int) :: pending
    real(c_double) :: committed_time
    integer(c_int64_t) :: interfaces
  end type

  ! calor_interface_quality of calor.h.
  type, public, bind(c) :: calor_interface_quality_t
    integer(c_int64_t) :: faces
    real(c_double) :: max_distance, area_mismatch
    integer(c_int64_t) :: unmatched, first_unmatched
    real(c_double) :: solid_area, face_area
    integer(c_int64_t) :: elements_without_faces
    integer(c_int32_t) :: parts
    integer(c_int64_t) :: part_faces, part_unmatched
  end type

  ! One interface's load in a step: made by calor_flux, calor_robin or
  ! calor_mixed, which point at the caller's arrays (TARGETs).
  type, public :: calor_load_t
    character(len=:), allocatable :: interface
    integer(c_int) :: kind = 0
    real(c_double), pointer, contiguous :: q(:) => null(), h(:) => null(), t_ref(:) => null(), t_wall(:) => null()
    real(c_double), pointer, contiguous :: radiation(:) => null()
  end type

  type, bind(c) :: c_load
    type(c_ptr) :: interface
    integer(c_int) :: kind
    integer(c_size_t) :: faces
    type(c_ptr) :: q, h, t_ref, t_wall, radiation
  end type

  type, bind(c) :: c_step_options
    integer(c_int) :: tentative
    type(c_ptr) :: request_id
    integer(c_int) :: has_expected_time
    real(c_double) :: expected_time, timeout_s
  end type

  interface
    integer(c_int) function c_connect(address, token, ca_file, timeout_s, out) bind(c, name="calor_connect")
      import :: c_int, c_char, c_double, c_ptr
      character(kind=c_char), intent(in) :: address(*), token(*), ca_file(*)
      real(c_double), value :: timeout_s
      type(c_ptr), intent(out) :: out
    end function
    integer(c_int) function c_client_set_trace_context(c, traceparent, tracestate) &
        bind(c, name="calor_client_set_trace_context")
      import :: c_int, c_char, c_ptr
      type(c_ptr), value :: c
      character(kind=c_char), intent(in) :: traceparent(*), tracestate(*)
    end function
    subroutine c_client_free(c) bind(c, name="calor_client_free")
      import :: c_ptr
      type(c_ptr), value :: c
    end subroutine
    subroutine c_domain_free(d) bind(c, name="calor_domain_free")
      import :: c_ptr
      type(c_ptr), value :: d
    end subroutine
    type(c_ptr) function c_client_error_message(c) bind(c, name="calor_client_error_message")
      import :: c_ptr
      type(c_ptr), value :: c
    end function
    type(c_ptr) function c_client_error_field(c) bind(c, name="calor_client_error_field")
      import :: c_ptr
      type(c_ptr), value :: c
    end function
    type(c_ptr) function c_domain_error_message(d) bind(c, name="calor_domain_error_message")
      import :: c_ptr
      type(c_ptr), value :: d
    end function
    type(c_ptr) function c_domain_error_field(d) bind(c, name="calor_domain_error_field")
      import :: c_ptr
      type(c_ptr), value :: d
    end function
    integer(c_int) function c_domain_create(c, scene, backend, precision, out) bind(c, name="calor_domain_create")
      import :: c_int, c_char, c_ptr
      type(c_ptr), value :: c
      character(kind=c_char), intent(in) :: scene(*)
      integer(c_int), value :: backend, precision
      type(c_ptr), intent(out) :: out
    end function
    integer(c_int) function c_domain_restore(c, name, backend, precision, out) bind(c, name="calor_domain_restore")
      import :: c_int, c_char, c_ptr
      type(c_ptr), value :: c
      character(kind=c_char), intent(in) :: name(*)
      integer(c_int), value :: backend, precision
      type(c_ptr), intent(out) :: out
    end function
    integer(c_int) function c_domain_delete(d, freed) bind(c, name="calor_domain_delete")
      import :: c_int, c_ptr
      type(c_ptr), value :: d, freed
    end function
    integer(c_int) function c_boundary_elements(d, name, n) bind(c, name="calor_boundary_elements")
      import :: c_int, c_char, c_ptr, c_size_t
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      integer(c_size_t), intent(out) :: n
    end function
    integer(c_int) function c_read_boundary(d, name, points, normals, areas, n) bind(c, name="calor_read_boundary")
      import :: c_int, c_char, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(out) :: points(*), normals(*), areas(*)
      integer(c_size_t), value :: n
    end function
    integer(c_int) function c_register_interface(d, name, centres, areas, n, tol, allow, q) &
        bind(c, name="calor_register_interface")
      import :: c_int, c_char, c_ptr, c_size_t, c_double, calor_interface_quality_t
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(in) :: centres(*), areas(*)
      integer(c_size_t), value :: n
      real(c_double), value :: tol
      integer(c_int), value :: allow
      type(calor_interface_quality_t), intent(out) :: q
    end function
    integer(c_int) function c_step(d, dt, loads, n, options, result) bind(c, name="calor_step")
      import :: c_int, c_ptr, c_size_t, c_double, c_load, c_step_options, calor_step_result_t
      type(c_ptr), value :: d
      real(c_double), value :: dt
      type(c_load), intent(in) :: loads(*)
      integer(c_size_t), value :: n
      type(c_step_options), intent(in) :: options
      type(calor_step_result_t), intent(out) :: result
    end function
    integer(c_int) function c_read_wall_temperatures(d, name, t_wall, n, time) &
        bind(c, name="calor_read_wall_temperatures")
      import :: c_int, c_char, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(out) :: t_wall(*)
      integer(c_size_t), value :: n
      real(c_double), intent(out) :: time
    end function
    integer(c_int) function c_domain_open(c, id, out) bind(c, name="calor_domain_open")
      import :: c_int, c_ptr, c_char
      type(c_ptr), value :: c
      character(kind=c_char), intent(in) :: id(*)
      type(c_ptr), intent(out) :: out
    end function
    integer(c_int) function c_domain_set_part(d, index, count) bind(c, name="calor_domain_set_part")
      import :: c_int, c_ptr, c_int32_t
      type(c_ptr), value :: d
      integer(c_int32_t), value :: index, count
    end function
    integer(c_int) function c_domain_set_response(d, on) bind(c, name="calor_domain_set_response")
      import :: c_int, c_ptr
      type(c_ptr), value :: d
      integer(c_int), value :: on
    end function
    integer(c_int) function c_domain_set_acceleration(d, a) bind(c, name="calor_domain_set_acceleration")
      import :: c_int, c_ptr, calor_acceleration_t
      type(c_ptr), value :: d
      type(calor_acceleration_t), intent(in) :: a
    end function
    integer(c_int) function c_domain_set_exchange(d, method, fluid_h) bind(c, name="calor_domain_set_exchange")
      import :: c_int, c_ptr, c_double
      type(c_ptr), value :: d
      integer(c_int), value :: method
      real(c_double), value :: fluid_h
    end function
    integer(c_int) function c_step_exchange_h(d, name, h, n) bind(c, name="calor_step_exchange_h")
      import :: c_int, c_char, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(out) :: h(*)
      integer(c_size_t), value :: n
    end function
    integer(c_int) function c_step_convergence(d, name, out) bind(c, name="calor_step_convergence")
      import :: c_int, c_ptr, calor_convergence_t
      type(c_ptr), value :: d, name
      type(calor_convergence_t), intent(out) :: out
    end function
    integer(c_int) function c_step_h_solid(d, name, h, n) bind(c, name="calor_step_h_solid")
      import :: c_int, c_char, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(out) :: h(*)
      integer(c_size_t), value :: n
    end function
    integer(c_int) function c_commit(d) bind(c, name="calor_commit")
      import :: c_int, c_ptr
      type(c_ptr), value :: d
    end function
    integer(c_int) function c_rollback(d) bind(c, name="calor_rollback")
      import :: c_int, c_ptr
      type(c_ptr), value :: d
    end function
    integer(c_int) function c_read_temperature(d, t, n) bind(c, name="calor_read_temperature")
      import :: c_int, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      real(c_double), intent(out) :: t(*)
      integer(c_size_t), value :: n
    end function
    integer(c_int) function c_write_temperature(d, t, n) bind(c, name="calor_write_temperature")
      import :: c_int, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      real(c_double), intent(in) :: t(*)
      integer(c_size_t), value :: n
    end function
    integer(c_int) function c_read_probe(d, name, values, points, n, time) bind(c, name="calor_read_probe")
      import :: c_int, c_char, c_ptr, c_size_t, c_double
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(out) :: values(*)
      type(c_ptr), value :: points
      integer(c_size_t), value :: n
      real(c_double), intent(out) :: time
    end function
    integer(c_int) function c_snapshot(d, name, time, bytes) bind(c, name="calor_snapshot")
      import :: c_int, c_char, c_ptr, c_double
      type(c_ptr), value :: d
      character(kind=c_char), intent(in) :: name(*)
      real(c_double), intent(out) :: time
      type(c_ptr), value :: bytes
    end function
    integer(c_int) function c_domain_info(d, info) bind(c, name="calor_domain_get_info")
      import :: c_int, c_ptr, calor_domain_info_t
      type(c_ptr), value :: d
      type(calor_domain_info_t), intent(out) :: info
    end function
    integer(c_size_t) function c_strlen(s) bind(c, name="strlen")
      import :: c_size_t, c_ptr
      type(c_ptr), value :: s
    end function
  end interface

  ! A refusal of this module's own (an array of the wrong shape), reported by
  ! calor_error_message/field in place of the handle's until the next call.
  logical :: local_set = .false.
  character(len=:), allocatable :: local_message, local_field

  interface calor_free
    module procedure free_client, free_domain
  end interface
  interface calor_error_message
    module procedure client_error_message, domain_error_message
  end interface
  interface calor_error_field
    module procedure client_error_field, domain_error_field
  end interface

  public :: calor_domain_open, calor_domain_set_part, calor_domain_set_response, calor_step_h_solid
  public :: calor_domain_set_acceleration, calor_step_convergence
  public :: calor_domain_set_exchange, calor_step_exchange_h
  public :: calor_set_trace_context
  public :: calor_connect, calor_free, calor_error_message, calor_error_field, calor_domain_create, &
            calor_domain_restore, calor_domain_delete, calor_domain_get_info, calor_boundary_elements, &
            calor_read_boundary, calor_register_interface, calor_step, calor_flux, calor_robin, calor_mixed, &
            calor_radiative_flux, calor_irradiation, &
            calor_step_flux, calor_step_robin, calor_step_mixed, &
            calor_read_wall_temperatures, calor_commit, calor_rollback, calor_read_temperature, &
            calor_write_temperature, calor_read_probe, &
            calor_snapshot

contains

  ! A Fortran string as a NUL-terminated C string (trailing blanks dropped).
  pure function cstr(s) result(out)
    character(len=*), intent(in) :: s
    character(kind=c_char) :: out(len_trim(s) + 1)
    integer :: i
    do i = 1, len_trim(s)
      out(i) = s(i:i)
    end do
    out(len_trim(s) + 1) = c_null_char
  end function

  subroutine clear_local()
    local_set = .false.
  end subroutine

  ! Refuses a call before it reaches the library: CALOR_INVALID_ARGUMENT.
  subroutine refuse(status, field, message)
    integer, intent(out) :: status
    character(len=*), intent(in) :: field, message
    local_set = .true.
    local_field = field
    local_message = field // ": " // message
    status = CALOR_INVALID_ARGUMENT
  end subroutine

  ! A C string owned by the library, copied into a Fortran string.
  function fstr(p) result(out)
    type(c_ptr), intent(in) :: p
    character(len=:), allocatable :: out
    character(kind=c_char), pointer :: chars(:)
    integer :: i, n
    if (.not. c_associated(p)) then
      out = ""
      return
    end if
    n = int(c_strlen(p))
    call c_f_pointer(p, chars, [n])
    allocate(character(len=n) :: out)
    do i = 1, n
      out(i:i) = chars(i)
    end do
  end function

  ! Connects to a daemon (address "host:port"); timeout [s], 0 for none.
  subroutine calor_connect(client, address, status, token, ca_file, timeout)
    type(calor_client_t), intent(out) :: client
    character(len=*), intent(in) :: address
    integer, intent(out) :: status
    character(len=*), intent(in), optional :: token, ca_file
    real(c_double), intent(in), optional :: timeout
    character(len=:), allocatable :: tok, ca
    real(c_double) :: t
    tok = ""
    ca = ""
    t = 0.0_c_double
    if (present(token)) tok = token
    if (present(ca_file)) ca = ca_file
    if (present(timeout)) t = timeout
    call clear_local()
    status = c_connect(cstr(address), cstr(tok), cstr(ca), t, client%ptr)
  end subroutine

  ! The caller's W3C trace context for the client's later calls
  ! (calor_client_set_trace_context); traceparent "" stops sending one.
  subroutine calor_set_trace_context(client, traceparent, status, tracestate)
    type(calor_client_t), intent(in) :: client
    character(len=*), intent(in) :: traceparent
    integer, intent(out) :: status
    character(len=*), intent(in), optional :: tracestate
    character(len=:), allocatable :: ts
    ts = ""
    if (present(tracestate)) ts = tracestate
    call clear_local()
    status = c_client_set_trace_context(client%ptr, cstr(traceparent), cstr(ts))
  end subroutine

  subroutine free_client(client)
    type(calor_client_t), intent(inout) :: client
    call c_client_free(client%ptr)
    client%ptr = c_null_ptr
  end subroutine

  subroutine free_domain(domain)
    type(calor_domain_t), intent(inout) :: domain
    call c_domain_free(domain%ptr)
    domain%ptr = c_null_ptr
  end subroutine

  function client_error_message(client) result(m)
    type(calor_client_t), intent(in) :: client
    character(len=:), allocatable :: m
    if (local_set) then
      m = local_message
    else
      m = fstr(c_client_error_message(client%ptr))
    end if
  end function
  function client_error_field(client) result(m)
    type(calor_client_t), intent(in) :: client
    character(len=:), allocatable :: m
    if (local_set) then
      m = local_field
    else
      m = fstr(c_client_error_field(client%ptr))
    end if
  end function
  function domain_error_message(domain) result(m)
    type(calor_domain_t), intent(in) :: domain
    character(len=:), allocatable :: m
    if (local_set) then
      m = local_message
    else
      m = fstr(c_domain_error_message(domain%ptr))
    end if
  end function
  function domain_error_field(domain) result(m)
    type(calor_domain_t), intent(in) :: domain
    character(len=:), allocatable :: m
    if (local_set) then
      m = local_field
    else
      m = fstr(c_domain_error_field(domain%ptr))
    end if
  end function

  ! Builds a domain from a scene's TOML text.
  subroutine calor_domain_create(client, scene_toml, domain, status, backend, precision)
    type(calor_client_t), intent(in) :: client
    character(len=*), intent(in) :: scene_toml
    type(calor_domain_t), intent(out) :: domain
    integer, intent(out) :: status
    integer, intent(in), optional :: backend, precision
    integer(c_int) :: b, p
    b = CALOR_BACKEND_DEFAULT
    p = CALOR_PRECISION_DEFAULT
    if (present(backend)) b = int(backend, c_int)
    if (present(precision)) p = int(precision, c_int)
    call clear_local()
    status = c_domain_create(client%ptr, cstr(scene_toml), b, p, domain%ptr)
  end subroutine

  ! A handle on a domain the daemon already holds, by its id (e.g. the one
  ! rank 0 created, broadcast to the other ranks).
  subroutine calor_domain_open(client, domain_id, domain, status)
    type(calor_client_t), intent(in) :: client
    character(len=*), intent(in) :: domain_id
    type(calor_domain_t), intent(out) :: domain
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_open(client%ptr, cstr(domain_id), domain%ptr)
  end subroutine

  ! Makes the handle speak for part `index` (0-based, e.g. the MPI rank) of
  ! `count` parts (calor_domain_set_part of calor.h): registrations, steps,
  ! commits and rollbacks become collective, each part with its own faces.
  subroutine calor_domain_set_part(domain, index, count, status)
    type(calor_domain_t), intent(in) :: domain
    integer, intent(in) :: index, count
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_set_part(domain%ptr, int(index, c_int32_t), int(count, c_int32_t))
  end subroutine

  ! From now on the handle's steps also ask for the solid's response
  ! (calor_domain_set_response of calor.h); read it with calor_step_h_solid.
  subroutine calor_domain_set_response(domain, on, status)
    type(calor_domain_t), intent(in) :: domain
    logical, intent(in) :: on
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_set_response(domain%ptr, merge(1_c_int, 0_c_int, on))
  end subroutine

  ! The acceleration the following registrations ask for
  ! (calor_domain_set_acceleration of calor.h); method CALOR_ACCELERATION_NONE: none.
  subroutine calor_domain_set_acceleration(domain, acceleration, status)
    type(calor_domain_t), intent(in) :: domain
    type(calor_acceleration_t), intent(in) :: acceleration
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_set_acceleration(domain%ptr, acceleration)
  end subroutine

  ! The exchange the following registrations ask for (calor_domain_set_exchange
  ! of calor.h): CALOR_EXCHANGE_ROBIN answers the fluxes with the daemon's
  ! Robin coefficient; fluid_h [W/(m^2 K)] before one is measured (0: none).
  subroutine calor_domain_set_exchange(domain, method, fluid_h, status)
    type(calor_domain_t), intent(in) :: domain
    integer, intent(in) :: method
    real(c_double), intent(in) :: fluid_h
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_set_exchange(domain%ptr, int(method, c_int), fluid_h)
  end subroutine

  ! The last step's exchange coefficients h(faces) of an interface [W/(m^2 K)]
  ! (calor_step_exchange_h of calor.h).
  subroutine calor_step_exchange_h(domain, interface, h, status)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: interface
    real(c_double), intent(out), contiguous :: h(:)
    integer, intent(out) :: status
    call clear_local()
    status = c_step_exchange_h(domain%ptr, cstr(interface), h, int(size(h), c_size_t))
  end subroutine

  ! The last step's convergence of an accelerated interface, or of all
  ! together when `interface` is absent (calor_step_convergence of calor.h).
  subroutine calor_step_convergence(domain, convergence, status, interface)
    type(calor_domain_t), intent(in) :: domain
    type(calor_convergence_t), intent(out) :: convergence
    integer, intent(out) :: status
    character(len=*), intent(in), optional :: interface
    character(kind=c_char), allocatable, target :: name(:)
    call clear_local()
    if (present(interface)) then
      name = cstr(interface)
      status = c_step_convergence(domain%ptr, c_loc(name), convergence)
    else
      status = c_step_convergence(domain%ptr, c_null_ptr, convergence)
    end if
  end subroutine

  ! The last step's solid conductances h(faces) of an interface [W/(m^2 K)]
  ! (calor_step_h_solid of calor.h).
  subroutine calor_step_h_solid(domain, interface, h, status)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: interface
    real(c_double), intent(out), contiguous :: h(:)
    integer, intent(out) :: status
    call clear_local()
    status = c_step_h_solid(domain%ptr, cstr(interface), h, int(size(h), c_size_t))
  end subroutine

  ! Builds a domain from a snapshot file in the daemon's state folder.
  subroutine calor_domain_restore(client, snapshot_name, domain, status)
    type(calor_client_t), intent(in) :: client
    character(len=*), intent(in) :: snapshot_name
    type(calor_domain_t), intent(out) :: domain
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_restore(client%ptr, cstr(snapshot_name), 0_c_int, 0_c_int, domain%ptr)
  end subroutine

  ! Deletes the domain on the daemon (the handle still needs calor_free).
  subroutine calor_domain_delete(domain, status)
    type(calor_domain_t), intent(in) :: domain
    integer, intent(out) :: status
    call clear_local()
    status = c_domain_delete(domain%ptr, c_null_ptr)
  end subroutine

  ! The domain's figures (particles, time, committed_time, pending, ...).
  subroutine calor_domain_get_info(domain, info, status)
    type(calor_domain_t), intent(in) :: domain
    type(calor_domain_info_t), intent(out) :: info
    integer, intent(out) :: status
    call clear_local()
    call clear_local()
    status = c_domain_info(domain%ptr, info)
  end subroutine

  subroutine calor_boundary_elements(domain, boundary, n, status)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: boundary
    integer(c_size_t), intent(out) :: n
    integer, intent(out) :: status
    call clear_local()
    status = c_boundary_elements(domain%ptr, cstr(boundary), n)
  end subroutine

  ! A coupled boundary's elements: points(3, n) [m], normals(3, n), areas(n) [m^2].
  subroutine calor_read_boundary(domain, boundary, points, normals, areas, status)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: boundary
    real(c_double), intent(out), contiguous :: points(:, :), normals(:, :), areas(:)
    integer, intent(out) :: status
    if (size(points, 1) /= 3 .or. size(normals, 1) /= 3 .or. size(points, 2) /= size(areas) &
        .or. size(normals, 2) /= size(areas)) then
      call refuse(status, "points", "points and normals must be (3, n) with n = size(areas)")
      return
    end if
    call clear_local()
    status = c_read_boundary(domain%ptr, cstr(boundary), points, normals, areas, int(size(areas), c_size_t))
  end subroutine

  ! Registers the flow code's faces: centres(3, n) [m], areas(n) [m^2].
  subroutine calor_register_interface(domain, boundary, centres, areas, status, tolerance, allow_unmatched, quality)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: boundary
    real(c_double), intent(in), contiguous :: centres(:, :), areas(:)
    integer, intent(out) :: status
    real(c_double), intent(in), optional :: tolerance
    logical, intent(in), optional :: allow_unmatched
    type(calor_interface_quality_t), intent(out), optional :: quality
    type(calor_interface_quality_t) :: q
    real(c_double) :: tol
    integer(c_int) :: allow
    tol = 0.0_c_double
    allow = 0
    if (present(tolerance)) tol = tolerance
    if (present(allow_unmatched)) then
      if (allow_unmatched) allow = 1
    end if
    if (size(centres, 1) /= 3 .or. size(centres, 2) /= size(areas)) then
      call refuse(status, "centres", "must be (3, n) with n = size(areas)")
      return
    end if
    call clear_local()
    status = c_register_interface(domain%ptr, cstr(boundary), centres, areas, int(size(areas), c_size_t), tol, allow, q)
    if (present(quality)) quality = q
  end subroutine

  ! A heat flux into the solid q(n) [W/m^2] on `interface`; t_wall(n)
  ! receives its wall temperatures [K]. The arrays must be TARGETs that
  ! outlive the step call.
  function calor_flux(interface, q, t_wall) result(l)
    character(len=*), intent(in) :: interface
    real(c_double), target, contiguous :: q(:), t_wall(:)
    type(calor_load_t) :: l
    l%interface = interface
    l%kind = LOAD_FLUX
    l%q => q
    l%t_wall => t_wall
  end function

  ! Convection q = h (t_ref - T_wall): h(n) [W/(m^2 K)], t_ref(n) [K].
  function calor_robin(interface, h, t_ref, t_wall) result(l)
    character(len=*), intent(in) :: interface
    real(c_double), target, contiguous :: h(:), t_ref(:), t_wall(:)
    type(calor_load_t) :: l
    l%interface = interface
    l%kind = LOAD_ROBIN
    l%h => h
    l%t_ref => t_ref
    l%t_wall => t_wall
  end function

  ! q + h (t_ref - T_wall) per face.
  function calor_mixed(interface, q, h, t_ref, t_wall) result(l)
    character(len=*), intent(in) :: interface
    real(c_double), target, contiguous :: q(:), h(:), t_ref(:), t_wall(:)
    type(calor_load_t) :: l
    l%interface = interface
    l%kind = LOAD_MIXED
    l%q => q
    l%h => h
    l%t_ref => t_ref
    l%t_wall => t_wall
  end function

  ! calor_mixed plus the net radiative flux into the solid q_radiative(n)
  ! [W/m^2] that the flow code's radiation model computed.
  function calor_radiative_flux(interface, q, h, t_ref, q_radiative, t_wall) result(l)
    character(len=*), intent(in) :: interface
    real(c_double), target, contiguous :: q(:), h(:), t_ref(:), q_radiative(:), t_wall(:)
    type(calor_load_t) :: l
    l = calor_mixed(interface, q, h, t_ref, t_wall)
    l%kind = LOAD_RADIATIVE_FLUX
    l%radiation => q_radiative
  end function

  ! calor_mixed plus the irradiation g(n) [W/m^2] incident on the wall: a
  ! wall whose scene gives it an emissivity absorbs eps g and emits
  ! eps sigma T_wall^4 in the solid's own step.
  function calor_irradiation(interface, q, h, t_ref, g, t_wall) result(l)
    character(len=*), intent(in) :: interface
    real(c_double), target, contiguous :: q(:), h(:), t_ref(:), g(:), t_wall(:)
    type(calor_load_t) :: l
    l = calor_mixed(interface, q, h, t_ref, t_wall)
    l%kind = LOAD_IRRADIATION
    l%radiation => g
  end function

  ! One coupling step of dt [s] with the loads of several interfaces
  ! (calor_flux, calor_robin, calor_mixed, calor_radiative_flux,
  ! calor_irradiation); each load's t_wall receives its
  ! wall temperatures. tentative: a step to commit or roll back.
  subroutine calor_step(domain, dt, loads, status, tentative, result)
    type(calor_domain_t), intent(in) :: domain
    real(c_double), intent(in) :: dt
    type(calor_load_t), intent(in) :: loads(:)
    integer, intent(out) :: status
    logical, intent(in), optional :: tentative
    type(calor_step_result_t), intent(out), optional :: result
    character(kind=c_char), allocatable, target :: names(:, :)
    type(c_load) :: c(size(loads))
    type(c_step_options) :: o
    type(calor_step_result_t) :: r
    integer :: i, k, n, longest
    call clear_local()
    longest = 0
    do i = 1, size(loads)
      longest = max(longest, len_trim(loads(i)%interface))
    end do
    allocate(names(longest + 1, size(loads)))
    do i = 1, size(loads)
      if (.not. associated(loads(i)%t_wall)) then
        call refuse(status, "loads%t_wall", "load " // loads(i)%interface // " has no t_wall array")
        return
      end if
      n = size(loads(i)%t_wall)
      if ((loads(i)%kind /= LOAD_ROBIN .and. .not. same(loads(i)%q, n)) .or. &
          (loads(i)%kind /= LOAD_FLUX .and. .not. (same(loads(i)%h, n) .and. same(loads(i)%t_ref, n))) .or. &
          (loads(i)%kind >= LOAD_RADIATIVE_FLUX .and. .not. same(loads(i)%radiation, n))) then
        call refuse(status, "loads%t_wall", "the arrays of load " // loads(i)%interface // &
                    " must have one length, the registered faces")
        return
      end if
      do k = 1, len_trim(loads(i)%interface)
        names(k, i) = loads(i)%interface(k:k)
      end do
      names(len_trim(loads(i)%interface) + 1, i) = c_null_char
      c(i) = c_load(c_loc(names(1, i)), loads(i)%kind, int(n, c_size_t), c_null_ptr, c_null_ptr, c_null_ptr, &
                    c_null_ptr, c_null_ptr)
      if (n > 0) then
        c(i)%t_wall = c_loc(loads(i)%t_wall)
        if (loads(i)%kind /= LOAD_ROBIN) c(i)%q = c_loc(loads(i)%q)
        if (loads(i)%kind /= LOAD_FLUX) then
          c(i)%h = c_loc(loads(i)%h)
          c(i)%t_ref = c_loc(loads(i)%t_ref)
        end if
        if (loads(i)%kind >= LOAD_RADIATIVE_FLUX) c(i)%radiation = c_loc(loads(i)%radiation)
      end if
    end do
    o = c_step_options(0, c_null_ptr, 0, 0.0_c_double, 0.0_c_double)
    if (present(tentative)) then
      if (tentative) o%tentative = 1
    end if
    status = c_step(domain%ptr, dt, c, int(size(loads), c_size_t), o, r)
    if (present(result)) result = r
  contains
    logical function same(a, m)
      real(c_double), pointer, contiguous, intent(in) :: a(:)
      integer, intent(in) :: m
      same = associated(a)
      if (same) same = size(a) == m
    end function
  end subroutine

  ! One step with a heat flux into the solid q(n) [W/m^2] on one interface.
  subroutine calor_step_flux(domain, interface, dt, q, t_wall, status, tentative, result)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: interface
    real(c_double), intent(in) :: dt
    real(c_double), target, contiguous :: q(:), t_wall(:)
    integer, intent(out) :: status
    logical, intent(in), optional :: tentative
    type(calor_step_result_t), intent(out), optional :: result
    call calor_step(domain, dt, [calor_flux(interface, q, t_wall)], status, tentative, result)
  end subroutine

  ! One step with convection q = h (t_ref - T_wall) on one interface.
  subroutine calor_step_robin(domain, interface, dt, h, t_ref, t_wall, status, tentative, result)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: interface
    real(c_double), intent(in) :: dt
    real(c_double), target, contiguous :: h(:), t_ref(:), t_wall(:)
    integer, intent(out) :: status
    logical, intent(in), optional :: tentative
    type(calor_step_result_t), intent(out), optional :: result
    call calor_step(domain, dt, [calor_robin(interface, h, t_ref, t_wall)], status, tentative, result)
  end subroutine

  ! One step with q + h (t_ref - T_wall) per face on one interface.
  subroutine calor_step_mixed(domain, interface, dt, q, h, t_ref, t_wall, status, tentative, result)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: interface
    real(c_double), intent(in) :: dt
    real(c_double), target, contiguous :: q(:), h(:), t_ref(:), t_wall(:)
    integer, intent(out) :: status
    logical, intent(in), optional :: tentative
    type(calor_step_result_t), intent(out), optional :: result
    call calor_step(domain, dt, [calor_mixed(interface, q, h, t_ref, t_wall)], status, tentative, result)
  end subroutine

  ! An interface's current wall temperatures t_wall(faces) [K], nothing
  ! advanced, and the state's time [s] (calor_read_wall_temperatures).
  subroutine calor_read_wall_temperatures(domain, interface, t_wall, status, time)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: interface
    real(c_double), intent(out), contiguous :: t_wall(:)
    integer, intent(out) :: status
    real(c_double), intent(out), optional :: time
    real(c_double) :: t
    call clear_local()
    status = c_read_wall_temperatures(domain%ptr, cstr(interface), t_wall, int(size(t_wall), c_size_t), t)
    if (present(time)) time = t
  end subroutine

  subroutine calor_commit(domain, status)
    type(calor_domain_t), intent(in) :: domain
    integer, intent(out) :: status
    call clear_local()
    status = c_commit(domain%ptr)
  end subroutine

  subroutine calor_rollback(domain, status)
    type(calor_domain_t), intent(in) :: domain
    integer, intent(out) :: status
    call clear_local()
    status = c_rollback(domain%ptr)
  end subroutine

  ! The temperature field t(n) [K], n the particle count.
  subroutine calor_read_temperature(domain, t, status)
    type(calor_domain_t), intent(in) :: domain
    real(c_double), intent(out), contiguous :: t(:)
    integer, intent(out) :: status
    call clear_local()
    status = c_read_temperature(domain%ptr, t, int(size(t), c_size_t))
  end subroutine

  subroutine calor_write_temperature(domain, t, status)
    type(calor_domain_t), intent(in) :: domain
    real(c_double), intent(in), contiguous :: t(:)
    integer, intent(out) :: status
    call clear_local()
    status = c_write_temperature(domain%ptr, t, int(size(t), c_size_t))
  end subroutine

  ! A scene probe's temperatures values(n) [K] and the state's time [s].
  subroutine calor_read_probe(domain, name, values, status, time)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: name
    real(c_double), intent(out), contiguous :: values(:)
    integer, intent(out) :: status
    real(c_double), intent(out), optional :: time
    real(c_double) :: t
    call clear_local()
    status = c_read_probe(domain%ptr, cstr(name), values, c_null_ptr, int(size(values), c_size_t), t)
    if (present(time)) time = t
  end subroutine

  ! Writes a snapshot of the committed state as `name` ("" : "<domain id>.h5").
  subroutine calor_snapshot(domain, name, status, time)
    type(calor_domain_t), intent(in) :: domain
    character(len=*), intent(in) :: name
    integer, intent(out) :: status
    real(c_double), intent(out), optional :: time
    real(c_double) :: t
    call clear_local()
    status = c_snapshot(domain%ptr, cstr(name), t, c_null_ptr)
    if (present(time)) time = t
  end subroutine

end module calor
