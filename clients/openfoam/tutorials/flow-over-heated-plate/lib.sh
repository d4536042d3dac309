# Shared by Allrun and Allrun.monolithic: options, the run folder, the mesh.
# Sourced, not run.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

end_time=""            # [s]; default: system/controlDict's endTime (1 s)
mesh=fine              # fine: preCICE's 293 x 41 cells; coarse: 42 x 8 (tests); duct: 3D, 62 x 12 x 12
iterations=8           # exchanges (energy sweeps) per time step; Allrun.monolithic: 24
ks=100                 # plate conductivity [W/(m K)]; the gas has 100
scheme=robin           # calor-openfoam --scheme (measured: docs/openfoam.md)
relaxation=1           # calor-openfoam --relaxation
aitken=""              # calor-openfoam --aitken
spacing=""             # Calor particle spacing [m]; default: solid.toml's (fine) or 1/40 (coarse)
daemon=""              # calor-openfoam --daemon ADDR (default: it starts one)
restart=""             # continue the run in its folder from OpenFOAM's latest time
out=""                 # run folder (default: partitioned/ or monolithic/ here)
steady=""              # steady state: chtMultiRegionSimpleFoam, one exchange every $every iterations
adapter=native         # native: the compiled plug-in; external: calor-openfoam over externalCoupled
np=1                   # --adapter native: ranks of the decomposed fluid (each couples its own faces)
lib=""                 # --adapter native: libcalorOpenFOAM.so (default: clients/openfoam/native/lib/)
tolerance=0            # --adapter native: [K] no more exchanges in a time step once one moved the wall less (0: never)
every=20               # --steady: SIMPLE iterations between exchanges (calcFrequency)
acceleration=none      # --adapter native: none, constant, aitken or iqn-ils (the daemon's; needs --tolerance > 0)
reuse=""               # --adapter native, iqn-ils: earlier time steps reused (default: the daemon's)

usage() {
  sed -n '2,/^$/s/^# \{0,1\}//p' "$0"
  exit "${1:-0}"
}

parse_options() {
  while [ $# -gt 0 ]; do
    case "$1" in
      --end-time) end_time="$2"; shift 2 ;;
      --mesh) mesh="$2"; shift 2 ;;
      --iterations) iterations="$2"; shift 2 ;;
      --ks) ks="$2"; shift 2 ;;
      --scheme) scheme="$2"; shift 2 ;;
      --relaxation) relaxation="$2"; shift 2 ;;
      --aitken) aitken="--aitken"; shift ;;
      --no-aitken) aitken=""; shift ;;
      --spacing) spacing="$2"; shift 2 ;;
      --daemon) daemon="$2"; shift 2 ;;
      --restart) restart=1; shift ;;
      --out) out="$2"; shift 2 ;;
      --steady) steady=1; shift ;;
      --every) every="$2"; shift 2 ;;
      --adapter) adapter="$2"; shift 2 ;;
      --np) np="$2"; shift 2 ;;
      --lib) lib="$2"; shift 2 ;;
      --tolerance) tolerance="$2"; shift 2 ;;
      --acceleration) acceleration="$2"; shift 2 ;;
      --reuse) reuse="$2"; shift 2 ;;
      -h|--help) usage 0 ;;
      *) echo "$(basename "$0"): unknown option $1" >&2; usage 2 ;;
    esac
  done
  case "$mesh" in fine|coarse|duct) ;; *) echo "--mesh $mesh: fine, coarse or duct" >&2; exit 2 ;; esac
  solver=chtMultiRegionFoam
  [ -z "$steady" ] || solver=chtMultiRegionSimpleFoam
  [[ "$iterations" =~ ^[0-9]+$ ]] || { echo "--iterations $iterations: a whole number ≥ 0" >&2; exit 2; }
  case "$adapter" in native|external) ;; *) echo "--adapter $adapter: native or external" >&2; exit 2 ;; esac
  [[ "$np" =~ ^[1-9][0-9]*$ ]] || { echo "--np $np: a whole number ≥ 1" >&2; exit 2; }
  python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) >= 0 else 1)" "$tolerance" 2>/dev/null ||
    { echo "--tolerance $tolerance: a temperature change ≥ 0 [K]" >&2; exit 2; }
  case "$acceleration" in none|constant|aitken|iqn-ils) ;;
    *) echo "--acceleration $acceleration: none, constant, aitken or iqn-ils" >&2; exit 2 ;; esac
  [ -z "$reuse" ] || [[ "$reuse" =~ ^[0-9]+$ && "$reuse" -le 100 && "$acceleration" = iqn-ils ]] ||
    { echo "--reuse $reuse: a whole number of time steps in 0-100, with --acceleration iqn-ils" >&2; exit 2; }
}

foam_env() {
  if [ -z "${WM_PROJECT_DIR:-}" ]; then
    local rc
    rc="$(dpkg -L openfoam 2>/dev/null | grep '/etc/bashrc$' | head -1 || true)"
    [ -n "$rc" ] || { echo "OpenFOAM not found: install it (apt-get install openfoam) or source its bashrc" >&2; exit 1; }
    set +eu
    # shellcheck disable=SC1090
    source "$rc" 2>/dev/null
    set -eu
  fi
}

# new_case DIR [ONLOOP]: a fresh copy of case/ with the options applied;
# ONLOOP: the function object the energy sweeps call (partitioned).
new_case() {
  local dir="$1" onloop="${2:-}"
  rm -rf "$dir"
  cp -r "$here/case" "$dir"
  mv "$dir/0.orig" "$dir/0"
  if [ "$mesh" = coarse ]; then
    sed -i -e 's/^nxIn .*/nxIn    10;/' -e 's/^nxPlate .*/nxPlate 20;/' -e 's/^nxOut .*/nxOut   12;/' \
      -e 's/^nyFluid .*/nyFluid 8;/' -e 's/^nySolid .*/nySolid 8;/' "$dir/system/meshSettings"
  fi
  if [ "$mesh" = duct ]; then
    # 3D: the channel 0.5 m deep between no-slip side walls (frontAndBack a
    # wall: zero gradient of T, no slip; the pressures' catch-all), the
    # plate across the whole depth.
    sed -i -e 's/^depth .*/depth   0.5;/' -e 's/^nxIn .*/nxIn    10;/' -e 's/^nxPlate .*/nxPlate 40;/' \
      -e 's/^nxOut .*/nxOut   12;/' -e 's/^nyFluid .*/nyFluid 12;/' -e 's/^nySolid .*/nySolid 10;/' \
      -e 's/^nz .*/nz      12;/' -e 's/^sides .*/sides   wall;/' "$dir/system/meshSettings"
    sed -i 's/frontAndBack { type empty; }/frontAndBack { type zeroGradient; }/' "$dir/0/fluid/T" "$dir/0/solid/T"
    sed -i 's/frontAndBack { type empty; }/frontAndBack { type noSlip; }/' "$dir/0/fluid/U"
    sed -i '/frontAndBack { type empty; }/d' "$dir/0/fluid/p" "$dir/0/fluid/p_rgh" "$dir/0/solid/p"
    ! grep -q "type empty" "$dir"/0/*/* || { echo "new_case: an empty patch is left in the duct's fields" >&2; exit 1; }
  fi
  if [ -n "$end_time" ]; then
    # Written every 0.1 s (10 steps) and at the end: every gcd(10, steps) steps.
    local steps every
    steps=$(python3 -c "import sys; print(round(float(sys.argv[1]) / 0.01))" "$end_time")
    every=$(python3 -c "import math, sys; print(math.gcd(10, int(sys.argv[1])))" "$steps")
    sed -i -e "s/^endTime .*/endTime         $end_time;/" -e "s/^writeInterval .*/writeInterval   $every;/" \
      "$dir/system/controlDict"
  fi
  if [ "$iterations" -gt 0 ]; then
    {
      printf 'energyCoupling\n{\n    iterations %s;\n    interval   1;\n' "$iterations"
      [ -z "$onloop" ] || printf '    onLoop     (%s);\n' "$onloop"
      printf '}\n'
    } > "$dir/system/energyCoupling"
  else
    printf '// no energy sweeps\n' > "$dir/system/energyCoupling"
  fi
  [ -z "$steady" ] || make_steady "$dir"
  (cd "$dir" && blockMesh -region fluid > log.blockMesh.fluid)
}

# make_steady DIR: the same case solved for its steady state with SIMPLE
# (chtMultiRegionSimpleFoam; steady/ holds its schemes and solution
# settings), 2000 iterations unless --end-time.
make_steady() {
  local dir="$1"
  cp -r "$here/steady/." "$dir/"
  sed -i -e 's/^application .*/application     chtMultiRegionSimpleFoam;/' -e 's/^deltaT .*/deltaT          1;/' \
    -e "s/^endTime .*/endTime         ${end_time:-2000};/" -e 's/^writeInterval .*/writeInterval   500;/' \
    "$dir/system/controlDict"
}
