! A small real flow code in Fortran coupled to a Calor wall: hot gas flowing
! along a duct over a steel wall that a coolant cools from below.
!
!   gas_duct ADDR [SPACING]
!
! The gas: quasi-1D, unsteady energy equation, explicit upwind finite
! volumes along x (NG cells), mass flow MDOT, heat capacity CP:
!   rho cp A dT/dt + mdot cp dT/dx = -W q_wall
! The wall (Calor): a box L x W x T_WALL, its top face `hot` coupled by
! Robin (h, the gas temperature of the cell above), its bottom face `cold`
! coupled by a flux the coolant gives, q = H_C (T_C - T_wall) with last
! step's wall temperatures; its ends insulated. Each code has its own mesh:
! the gas registers NG x NY faces on each face, Calor has its elements.
!
! Conservation: the heat the gas gives up in a step is the heat Calor's
! Robin closure took (heat_in minus the coolant's flux heat), spread over
! the gas cells in proportion to h (T_gas - T_wall) of each. The program
! checks, over the whole run, that the gas's enthalpy loss (inflow - outflow
! - the change of its stored heat) equals the heat stored in the wall plus
! the heat conducted out to the coolant, to 1e-6 relative.
!
! Steady state: an independent computation (a finite-volume solve of the
! wall's 2D section at 0.5 mm, coupled to the same gas march, a banded direct
! solve per sweep) against the coupled run at its steady state: the gas
! outlet temperature and the wall's top temperature at the faces.
! Prints the figures; exits 1 if the balance or the steady state is off.
program gas_duct
  use, intrinsic :: iso_c_binding
  use calor
  implicit none

  ! Wall: steel [m], [kg/m^3], [J/(kg K)], [W/(m K)].
  real(c_double), parameter :: L = 0.2d0, W = 0.02d0, T_WALL = 0.01d0
  real(c_double), parameter :: RHO_S = 7800d0, C_S = 500d0, K_S = 20d0
  ! Gas: inlet temperature [K], mass flow [kg/s], cp [J/(kg K)], density
  ! [kg/m^3] and duct height [m] (its stored heat), wall heat-transfer
  ! coefficient [W/(m^2 K)].
  real(c_double), parameter :: T_IN = 600d0, MDOT = 5.6d-4, CP = 1100d0, RHO_G = 0.5d0, H_DUCT = 0.01d0
  real(c_double), parameter :: H_G = 200d0
  ! Coolant: temperature [K] and heat-transfer coefficient [W/(m^2 K)].
  real(c_double), parameter :: T_C = 300d0, H_C = 1000d0
  ! Meshes: gas cells along x, face strips across y.
  integer, parameter :: NG = 40, NY = 4
  ! Coupling step [s], most steps, steady when no wall face moves more than
  ! STEADY_TOL [K] in a step.
  real(c_double), parameter :: DT = 1d0, STEADY_TOL = 1d-7
  integer, parameter :: MAX_STEPS = 3000
  ! The reference's finite volumes: D [m], NX x NZ cells on the x-z section.
  real(c_double), parameter :: D = 5d-4
  integer, parameter :: NX = nint(L / D), NZ = nint(T_WALL / D), N = NX * NZ, B = NZ

  type(calor_client_t) :: client
  type(calor_domain_t) :: domain
  type(calor_step_result_t) :: r
  character(len=256) :: addr, arg
  character(len=2048) :: scene
  real(c_double) :: spacing
  real(c_double) :: centres_hot(3, NG * NY), centres_cold(3, NG * NY), areas(NG * NY)
  real(c_double), target :: h(NG * NY), t_ref(NG * NY), tw_hot(NG * NY), tw_cold(NG * NY), q_cold(NG * NY)
  real(c_double) :: tg(NG), tg_ref(NG), tw_ref(NG * NY), weight(NG)
  real(c_double) :: dxg, u, dtg, cap, q_top, q_bottom, e_wall, heat_out, gas_loss, e_gas0, inflow, outflow
  real(c_double) :: prev(NG * NY), change, err_outlet, err_wall, rise, balance
  integer :: status, i, j, f, step, sub, nsub
  logical :: ok

  call get_command_argument(1, addr)
  spacing = 0.0025d0
  if (command_argument_count() >= 2) then
    call get_command_argument(2, arg)
    read(arg, *) spacing
  end if

  ! ---- the wall's scene: top `hot` and bottom `cold` coupled, ends insulated
  write(scene, '(a, es23.16, a, 3(es23.16, a), 4(a))') &
    '[numerics]' // new_line('a') // 'spacing = ', spacing, new_line('a') // &
    'backend = "cpu"' // new_line('a') // 'precision = "f64"' // new_line('a') // &
    '[[material]]' // new_line('a') // 'name = "steel"' // new_line('a') // &
    'density = 7800.0' // new_line('a') // 'specific_heat = 500.0' // new_line('a') // &
    'conductivity = 20.0' // new_line('a') // '[[body]]' // new_line('a') // 'name = "wall"' // new_line('a') // &
    'material = "steel"' // new_line('a') // 'initial_temperature = 300.0' // new_line('a') // &
    'shape = { type = "box", min = [0.0, 0.0, 0.0], max = [', L, ', ', W, ', ', T_WALL, '] }', new_line('a'), &
    '[[boundary]]' // new_line('a') // 'name = "hot"' // new_line('a') // 'body = "wall"' // new_line('a') // &
    'faces = ["z+"]' // new_line('a') // 'type = "coupled"' // new_line('a'), &
    '[[boundary]]' // new_line('a') // 'name = "cold"' // new_line('a') // 'body = "wall"' // new_line('a') // &
    'faces = ["z-"]' // new_line('a') // 'type = "coupled"' // new_line('a'), ''

  call calor_connect(client, trim(addr), status, timeout=120d0)
  call check(status, 'connect', calor_error_message(client))
  call calor_domain_create(client, trim(scene), domain, status)
  call check(status, 'create', calor_error_message(client))

  ! ---- the flow code's faces: NG x NY rectangles on each face
  dxg = L / NG
  do i = 1, NG
    do j = 1, NY
      f = (i - 1) * NY + j
      centres_hot(:, f) = [(i - 0.5d0) * dxg, (j - 0.5d0) * W / NY, T_WALL]
      centres_cold(:, f) = [(i - 0.5d0) * dxg, (j - 0.5d0) * W / NY, 0d0]
      areas(f) = dxg * W / NY
    end do
  end do
  call calor_register_interface(domain, 'hot', centres_hot, areas, status)
  call check(status, 'register hot', calor_error_message(domain))
  call calor_register_interface(domain, 'cold', centres_cold, areas, status)
  call check(status, 'register cold', calor_error_message(domain))

  ! ---- the coupled run
  u = MDOT / (RHO_G * W * H_DUCT)
  cap = RHO_G * W * H_DUCT * dxg * CP ! a gas cell's heat capacity [J/K]
  nsub = ceiling(DT / (0.5d0 * dxg / u)) ! upwind CFL 0.5
  dtg = DT / nsub
  tg = T_IN
  tw_hot = 300d0
  tw_cold = 300d0
  e_gas0 = sum(cap * tg)
  inflow = 0d0
  outflow = 0d0
  e_wall = 0d0
  heat_out = 0d0
  h = H_G
  do step = 1, MAX_STEPS
    ! Robin on top: the gas cell's temperature at the start of the step.
    do i = 1, NG
      t_ref((i - 1) * NY + 1:i * NY) = tg(i)
    end do
    ! The coolant's flux into the wall from the wall's last temperatures.
    q_cold = H_C * (T_C - tw_cold)
    prev = tw_hot
    call calor_step(domain, DT, [calor_robin('hot', h, t_ref, tw_hot), calor_flux('cold', q_cold, tw_cold)], &
                    status, result=r)
    call check(status, 'step', calor_error_message(domain))
    q_bottom = r%interface_heat ! the flux loads' heat: the coolant's [J]
    q_top = r%heat_in - q_bottom ! what the Robin closure took from the gas [J]
    e_wall = e_wall + r%energy_change
    heat_out = heat_out - q_bottom
    ! The gas gives up q_top over the step, cell by cell as h (T_gas - T_wall).
    do i = 1, NG
      weight(i) = sum(H_G * areas((i - 1) * NY + 1:i * NY) * (tg(i) - tw_hot((i - 1) * NY + 1:i * NY)))
    end do
    if (abs(sum(weight)) > 0d0) then
      weight = weight / sum(weight)
    else
      weight = 1d0 / NG
    end if
    do sub = 1, nsub
      call march(tg, weight * q_top / DT, dtg)
    end do
    change = maxval(abs(tw_hot - prev))
    if (change < STEADY_TOL) exit
  end do
  gas_loss = inflow - outflow - (sum(cap * tg) - e_gas0)
  balance = abs(gas_loss - (e_wall + heat_out)) / abs(gas_loss)
  write(*, '(a, i0, a, es9.2, a)') 'coupled: steady after ', step, ' steps of 1 s (last change ', change, ' K)'
  write(*, '(a, f0.3, a, f0.3, a, f0.3, a, es9.2)') 'energy: gas loss ', gas_loss, ' J = wall stored ', e_wall, &
    ' J + conducted out ', heat_out, ' J; relative mismatch ', balance

  ! ---- the independent steady state
  call reference(tg_ref, tw_ref)
  rise = T_IN - T_C
  err_outlet = abs(tg(NG) - tg_ref(NG)) / rise
  err_wall = maxval(abs(tw_hot - tw_ref)) / rise
  write(*, '(a, f0.4, a, f0.4, a, es9.2, a)') 'steady: gas outlet ', tg(NG), ' K, reference ', tg_ref(NG), &
    ' K (', err_outlet, ' of T_in - T_c)'
  write(*, '(a, f0.4, a, f0.4, a, es9.2, a)') 'steady: wall top at the outlet face ', tw_hot(NG * NY), &
    ' K, reference ', tw_ref(NG * NY), ' K; largest difference over the faces ', err_wall, ' of T_in - T_c'

  call calor_domain_delete(domain, status)
  call calor_free(domain)
  call calor_free(client)
  ! Tolerances. The balance is exact up to rounding (the gas's sums over a
  ! million cell updates, Calor's own audit at 1e-12 in f64): measured
  ! 5e-11; 1e-6 is the requirement. The steady state differs by the SPH
  ! wall's discretisation error, measured (fractions of T_in - T_c, wall /
  ! outlet): 2.8e-4 / 7e-6 at 5 mm (2 particles through the wall),
  ! 4.2e-5 / 4e-6 at 2.5 mm, 2.4e-5 / 4e-6 at 1.25 mm, where the reference's
  ! own 0.5 mm cells set the floor. 2e-4 and 5e-5 pass 2.5 mm and finer
  ! with a margin of 4 and fail a wall resolved as coarsely as 5 mm.
  ok = balance <= 1d-6 .and. step < MAX_STEPS .and. err_outlet <= 5d-5 .and. err_wall <= 2d-4
  if (.not. ok) then
    write(*, '(a)') 'gas_duct: FAILED'
    error stop 1
  end if
  write(*, '(a)') 'gas_duct: ok'

contains

  ! One upwind step of the gas: inflow at T_IN, sink s(i) [W] per cell.
  subroutine march(t, s, dt_)
    real(c_double), intent(inout) :: t(NG)
    real(c_double), intent(in) :: s(NG), dt_
    real(c_double) :: upstream(NG)
    upstream(1) = T_IN
    upstream(2:NG) = t(1:NG - 1)
    inflow = inflow + MDOT * CP * T_IN * dt_
    outflow = outflow + MDOT * CP * t(NG) * dt_
    t = t + dt_ / cap * (MDOT * CP * (upstream - t) - s)
  end subroutine

  ! The steady state by finite volumes on the wall's x-z section (cells of
  ! D = 0.5 mm; per unit width), coupled to the steady upwind gas march:
  !   mdot cp (T_i - T_(i-1)) = -sum over the cell's columns of G (T_i - T_col),
  ! solved by sweeps: the gas from the wall, then the wall from the gas by
  ! a banded direct solve, until nothing moves by 1e-11 K.
  subroutine reference(tg_out, tw_out)
    real(c_double), intent(out) :: tg_out(NG), tw_out(NG * NY)
    real(c_double), allocatable :: a(:, :), rhs(:), t(:), tsurf(:)
    real(c_double) :: g_top, g_bot, gas(NG), old(NG), x, s
    integer :: ix, iz, p, c, it, cols, ic
    allocate(a(-B:B, N), rhs(N), t(N), tsurf(NX))
    g_top = D / (D / (2 * K_S) + 1 / H_G) ! W/(m K) per unit width: cell top to gas
    g_bot = D / (D / (2 * K_S) + 1 / H_C)
    cols = NX / NG
    gas = T_IN
    t = T_C
    do it = 1, 500
      old = gas
      ! The gas from the wall's top cells.
      do ic = 1, NG
        s = 0
        do ix = (ic - 1) * cols + 1, ic * cols
          s = s + g_top * t(idx(ix, NZ))
        end do
        gas(ic) = (MDOT / W * CP * merge(T_IN, gas(max(ic - 1, 1)), ic == 1) + s) / (MDOT / W * CP + cols * g_top)
      end do
      ! The wall from the gas: conductances K_S between cells (D/D per unit width).
      a = 0
      rhs = 0
      do ix = 1, NX
        do iz = 1, NZ
          p = idx(ix, iz)
          if (ix > 1) call link(a, p, idx(ix - 1, iz))
          if (ix < NX) call link(a, p, idx(ix + 1, iz))
          if (iz > 1) call link(a, p, idx(ix, iz - 1))
          if (iz < NZ) call link(a, p, idx(ix, iz + 1))
          if (iz == NZ) then
            a(0, p) = a(0, p) + g_top
            rhs(p) = rhs(p) + g_top * gas((ix - 1) / cols + 1)
          end if
          if (iz == 1) then
            a(0, p) = a(0, p) + g_bot
            rhs(p) = rhs(p) + g_bot * T_C
          end if
        end do
      end do
      call banded_solve(a, rhs, t)
      if (maxval(abs(gas - old)) < 1d-11) exit
    end do
    tg_out = gas
    ! The wall's top surface temperature per column, then at each face centre.
    do ix = 1, NX
      c = idx(ix, NZ)
      tsurf(ix) = (2 * K_S / D * t(c) + H_G * gas((ix - 1) / cols + 1)) / (2 * K_S / D + H_G)
    end do
    do f = 1, NG * NY
      x = centres_hot(1, f) / D + 0.5d0 ! in column units: column ix is centred at ix - 0.5
      ix = min(max(int(x), 1), NX - 1)
      tw_out(f) = tsurf(ix) + (x - ix) * (tsurf(ix + 1) - tsurf(ix))
    end do
  end subroutine

  ! The reference's cell (ix, iz) as a row of its matrix.
  integer function idx(ix_, iz_)
    integer, intent(in) :: ix_, iz_
    idx = (ix_ - 1) * NZ + iz_
  end function

  ! A conductance K_S (per unit width) between cells p_ and q_ in row p_.
  subroutine link(a, p_, q_)
    real(c_double), intent(inout) :: a(-B:, :)
    integer, intent(in) :: p_, q_
    a(0, p_) = a(0, p_) + K_S
    a(q_ - p_, p_) = a(q_ - p_, p_) - K_S
  end subroutine

  ! Gaussian elimination of a banded, diagonally dominant matrix stored as
  ! a(offset, row) with |offset| <= B (no pivoting needed).
  subroutine banded_solve(a, rhs, x)
    real(c_double), intent(inout) :: a(:, :), rhs(:)
    real(c_double), intent(out) :: x(:)
    integer :: bw, n, i, k, j
    real(c_double) :: m
    bw = (size(a, 1) - 1) / 2
    n = size(rhs)
    do i = 1, n - 1
      do k = i + 1, min(i + bw, n)
        ! row k, column i: offset i - k
        m = a(i - k + bw + 1, k) / a(bw + 1, i)
        if (m == 0) cycle
        do j = i, min(i + bw, n)
          a(j - k + bw + 1, k) = a(j - k + bw + 1, k) - m * a(j - i + bw + 1, i)
        end do
        rhs(k) = rhs(k) - m * rhs(i)
      end do
    end do
    do i = n, 1, -1
      x(i) = rhs(i)
      do j = i + 1, min(i + bw, n)
        x(i) = x(i) - a(j - i + bw + 1, i) * x(j)
      end do
      x(i) = x(i) / a(bw + 1, i)
    end do
  end subroutine

  subroutine check(st, what, message)
    integer, intent(in) :: st
    character(len=*), intent(in) :: what, message
    if (st /= CALOR_OK) then
      write(*, '(a, a, a, i0, a, a)') 'gas_duct: ', what, ': status ', st, ': ', message
      error stop 1
    end if
  end subroutine

end program
