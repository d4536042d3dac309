// calor.hpp against a real daemon: RAII, views, and exceptions carrying the
// status, the field and the reason.   test_calor_cpp ADDR
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "calor.hpp"

static int checks = 0;
#define CHECK(cond, what)                                                        \
  do {                                                                           \
    ++checks;                                                                    \
    if (!(cond)) {                                                               \
      std::fprintf(stderr, "%s:%d: check failed: %s (%s)\n", __FILE__, __LINE__, #cond, std::string(what).c_str()); \
      std::exit(1);                                                              \
    }                                                                            \
  } while (0)

// Runs f, which must throw calor::Error with `status` and a field naming `field`.
template <class F>
static void throws(F f, calor_status status, const std::string& field) {
  try {
    f();
  } catch (const calor::Error& e) {
    CHECK(e.status() == status, e.what());
    CHECK(e.field().find(field) != std::string::npos, "field '" + e.field() + "' for '" + field + "': " + e.what());
    CHECK(!e.message().empty(), e.what());
    return;
  }
  CHECK(false, "no calor::Error for " + field);
}

static const char* kScene =
    "[numerics]\nspacing = 0.01\nbackend = \"cpu\"\nprecision = \"f64\"\n"
    "[[material]]\nname = \"steel\"\ndensity = 7800.0\nspecific_heat = 500.0\nconductivity = 20.0\n"
    "[[body]]\nname = \"wall\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\n"
    "shape = { type = \"box\", min = [0.0, 0.0, 0.0], max = [0.1, 0.05, 0.05] }\n"
    "[[boundary]]\nname = \"wet\"\nbody = \"wall\"\nfaces = [\"x+\"]\ntype = \"coupled\"\n"
    "[[probe]]\nname = \"axis\"\npoints = [[0.05, 0.025, 0.025]]\n";

int main(int argc, char** argv) {
  if (argc != 2) return std::fprintf(stderr, "usage: %s ADDR\n", argv[0]), 2;
  throws([] { calor::Client bad("127.0.0.1:1", "", "", 5.0); }, CALOR_UNAVAILABLE, "");
  calor::Client client(argv[1], "", "", 30.0);
  throws([&] { client.create_domain("[numerics]\nspacing = -1.0\n"); }, CALOR_INVALID_ARGUMENT, "scene_toml");
  try {
    client.open_domain("no-such-domain");
    CHECK(false, "opened an unknown domain");
  } catch (const calor::Error& e) {
    CHECK(e.status() == CALOR_NOT_FOUND && e.reason() == "NOT_FOUND", e.what());
  }

  calor::Domain d = client.create_domain(kScene, CALOR_BACKEND_CPU, CALOR_PRECISION_F64);
  CHECK(d.boundaries() == std::vector<std::string>{"wet"}, "boundaries");
  calor::Boundary b = d.read_boundary("wet");
  CHECK(b.elements() == 25 && b.points.size() == 75, "25 elements");
  throws([&] { d.register_interface("wet", b.areas, b.areas); }, CALOR_INVALID_ARGUMENT, "centres");
  calor::InterfaceQuality q = d.register_interface("wet", b.points, b.areas);
  CHECK(q.faces == 25 && q.unmatched == 0, "registered");

  std::vector<double> flux(25, 1e4), t_wall(25, 0.0), short_q(24, 1e4);
  calor::StepResult r = d.step(0.5, {calor::Load::flux("wet", flux, t_wall)});
  CHECK(r.time == 0.5 && t_wall[0] > 300.0, "a step");
  throws([&] { d.step(0.5, {calor::Load::flux("wet", short_q, t_wall)}); }, CALOR_INVALID_ARGUMENT, "loads[0].t_wall");
  flux[3] = NAN;
  throws([&] { d.step(0.5, {calor::Load::flux("wet", flux, t_wall)}); }, CALOR_INVALID_ARGUMENT, "q");
  flux[3] = 1e4;
  std::vector<double> h(25, 50.0), t_gas(25, 500.0);
  calor::StepOptions tentative;
  tentative.tentative = true;
  r = d.step(0.5, {calor::Load::robin("wet", h, t_gas, t_wall)}, tentative);
  CHECK(r.tentative, "tentative");
  throws([&] { d.step(0.5, {}); }, CALOR_FAILED_PRECONDITION, "");
  // Radiation: a net radiative flux beside the convection (tentative, and
  // rolled back below), and an irradiation, which this boundary refuses:
  // its scene gives it no emissivity.
  std::vector<double> none(25, 0.0), q_radiative(25, 2e3);
  d.rollback();
  r = d.step(0.5, {calor::Load::radiative_flux("wet", none, h, t_gas, q_radiative, t_wall)}, tentative);
  CHECK(r.radiative_heat > 0.0 && r.radiative_heat == r.interface_heat, "the radiative heat is the flux sent");
  throws([&] { d.step(0.5, {calor::Load::irradiation("wet", none, h, t_gas, q_radiative, t_wall)}, tentative); },
         CALOR_INVALID_ARGUMENT, "loads[0].irradiation");
  throws([&] { d.step(0.5, {calor::Load::irradiation("wet", none, h, t_gas, short_q, t_wall)}); },
         CALOR_INVALID_ARGUMENT, "loads[0].radiation");
  d.rollback();
  CHECK(d.info().time == 0.5, "rolled back");
  std::vector<double> seen(25, 0.0);
  double t_read = -1.0;
  d.wall_temperatures("wet", seen, &t_read);
  CHECK(t_read == 0.5 && seen[0] > 300.0, "wall temperatures read without a step");
  throws([&] { d.wall_temperatures("wet", short_q); }, CALOR_INVALID_ARGUMENT, "faces");
  calor::StepOptions stale;
  stale.has_expected_time = true;
  stale.expected_time = 99.0;
  try {
    d.step(0.5, {}, stale);
    CHECK(false, "a stale step ran");
  } catch (const calor::Error& e) {
    CHECK(e.status() == CALOR_ABORTED && e.reason() == "STALE_STATE", e.what());
  }

  std::vector<double> t = d.temperature(), x = d.positions();
  CHECK(t.size() == 250 && x.size() == 750, "fields");
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = 400.0;
  d.set_temperature(t);
  calor::ProbeValues p = d.probe("axis");
  CHECK(p.values.size() == 1 && std::abs(p.values[0] - 400.0) < 1e-9, "probe reads the written field");
  throws([&] { d.probe("nowhere"); }, CALOR_NOT_FOUND, "name");

  // Moves hand the handle over; the moved-from handle is empty.
  calor::Domain moved = std::move(d);
  CHECK(d.get() == nullptr && moved.get() != nullptr, "moved");
  std::vector<std::string> ids = client.domains();
  bool listed = false;
  for (const std::string& id : ids) listed = listed || id == moved.id();
  CHECK(listed, "listed");
  CHECK(moved.remove() > 0, "deleted");
  std::printf("calor C++ client: %d checks passed\n", checks);
  return 0;
}
