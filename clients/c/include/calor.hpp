// calor.hpp: a header-only C++17 layer over calor.h.
//
// RAII handles (calor::Client, calor::Domain: movable, not copyable), views
// over the caller's arrays (calor::View from a std::vector, a std::array, or
// a pointer and a length), and exceptions: every failed call throws
// calor::Error, which carries the status code, the field at fault, the
// ErrorReason and the daemon's message. Units as in calor.h (SI).
//
//   calor::Client c("127.0.0.1:50051");
//   calor::Domain d = c.create_domain(scene_text);
//   d.register_interface("wall", centres, areas);
//   std::vector<double> t(areas.size());
//   d.step(0.1, {calor::Load::flux("wall", q, t)});
#ifndef CALOR_HPP
#define CALOR_HPP

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "calor.h"

namespace calor {

// A failed call: status() is the calor_status (the gRPC code).
class Error : public std::runtime_error {
 public:
  Error(calor_status status, std::string message, std::string field, std::string reason)
      : std::runtime_error(std::string(calor_status_name(status)) + ": " + message),
        status_(status),
        message_(std::move(message)),
        field_(std::move(field)),
        reason_(std::move(reason)) {}
  calor_status status() const noexcept { return status_; }
  // The daemon's (or the library's) diagnosis.
  const std::string& message() const noexcept { return message_; }
  // The request field at fault, "" if none (e.g. "loads[0].q").
  const std::string& field() const noexcept { return field_; }
  // calor.v1's ErrorReason without its prefix, "" if none (e.g. "SOLVER_DIVERGED").
  const std::string& reason() const noexcept { return reason_; }

 private:
  calor_status status_;
  std::string message_, field_, reason_;
};

// A read-only view of doubles the caller owns.
struct View {
  const double* data = nullptr;
  std::size_t size = 0;
  View() = default;
  View(const double* d, std::size_t n) : data(d), size(n) {}
  View(const std::vector<double>& v) : data(v.data()), size(v.size()) {}  // NOLINT: implicit by design
  template <std::size_t N>
  View(const std::array<double, N>& a) : data(a.data()), size(N) {}  // NOLINT
};

// A writable view of doubles the caller owns.
struct MutView {
  double* data = nullptr;
  std::size_t size = 0;
  MutView() = default;
  MutView(double* d, std::size_t n) : data(d), size(n) {}
  MutView(std::vector<double>& v) : data(v.data()), size(v.size()) {}  // NOLINT
  template <std::size_t N>
  MutView(std::array<double, N>& a) : data(a.data()), size(N) {}  // NOLINT
};

// One interface's load in a step (see calor_load). The views must outlive
// the step call; t_wall, when given, receives the wall temperatures.
struct Load {
  std::string interface;
  calor_load_kind kind = CALOR_LOAD_KEEP;
  View q, h, t_ref;
  MutView t_wall;
  View radiation;  // RADIATIVE_FLUX: q_radiative; IRRADIATION: G [W/m^2]

  static Load flux(std::string name, View q, MutView t_wall = {}) {
    Load l{std::move(name), CALOR_LOAD_FLUX, q, {}, {}, t_wall};
    return l;
  }
  static Load robin(std::string name, View h, View t_ref, MutView t_wall = {}) {
    Load l{std::move(name), CALOR_LOAD_ROBIN, {}, h, t_ref, t_wall};
    return l;
  }
  static Load mixed(std::string name, View q, View h, View t_ref, MutView t_wall = {}) {
    Load l{std::move(name), CALOR_LOAD_MIXED, q, h, t_ref, t_wall};
    return l;
  }
  // mixed plus the net radiative flux into the solid [W/m^2].
  static Load radiative_flux(std::string name, View q, View h, View t_ref, View q_radiative, MutView t_wall = {}) {
    Load l{std::move(name), CALOR_LOAD_RADIATIVE_FLUX, q, h, t_ref, t_wall, q_radiative};
    return l;
  }
  // mixed plus the irradiation G [W/m^2] a wall with an emissivity absorbs and emits against.
  static Load irradiation(std::string name, View q, View h, View t_ref, View g, MutView t_wall = {}) {
    Load l{std::move(name), CALOR_LOAD_IRRADIATION, q, h, t_ref, t_wall, g};
    return l;
  }
  static Load keep(std::string name, MutView t_wall) {
    Load l{std::move(name), CALOR_LOAD_KEEP, {}, {}, {}, t_wall};
    return l;
  }
};

// Step options (calor_step_options), with defaults: a plain step.
struct StepOptions {
  bool tentative = false;
  std::string request_id;  // "" : a fresh one
  bool has_expected_time = false;
  double expected_time = 0.0;  // [s]
  double timeout_s = 0.0;      // [s], 0: the client's
};

using DomainInfo = calor_domain_info;
using StepResult = calor_step_result;
using InterfaceQuality = calor_interface_quality;

// A coupled boundary's elements (points and normals 3 per element).
struct Boundary {
  std::vector<double> points, normals, areas;
  std::size_t elements() const { return areas.size(); }
};

// A probe's temperatures [K] and points (3 per point) [m] at `time` [s].
struct ProbeValues {
  std::vector<double> values, points;
  double time = 0.0;
};

namespace detail {
template <class H>
[[noreturn]] inline void fail(calor_status s, const H* h, const char* (*msg)(const H*), const char* (*field)(const H*),
                              const char* (*reason)(const H*)) {
  throw Error(s, msg(h), field(h), reason(h));
}
}  // namespace detail

class Domain {
 public:
  Domain() = default;
  explicit Domain(calor_domain* d) noexcept : d_(d) {}
  Domain(Domain&& o) noexcept : d_(std::exchange(o.d_, nullptr)) {}
  Domain& operator=(Domain&& o) noexcept {
    if (this != &o) {
      calor_domain_free(d_);
      d_ = std::exchange(o.d_, nullptr);
    }
    return *this;
  }
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;
  ~Domain() { calor_domain_free(d_); }

  calor_domain* get() const noexcept { return d_; }
  std::string id() const { return calor_domain_id(d_); }

  DomainInfo info() {
    DomainInfo i{};
    check(calor_domain_get_info(d_, &i));
    return i;
  }

  // Deletes the domain on the daemon; answers the bytes freed.
  std::uint64_t remove() {
    std::uint64_t freed = 0;
    check(calor_domain_delete(d_, &freed));
    return freed;
  }

  std::vector<std::string> boundaries() const {
    std::vector<std::string> out;
    for (std::size_t i = 0; i < calor_domain_boundary_count(d_); ++i) out.emplace_back(calor_domain_boundary_name(d_, i));
    return out;
  }

  Boundary read_boundary(const std::string& name) {
    std::size_t n = 0;
    check(calor_boundary_elements(d_, name.c_str(), &n));
    Boundary b{std::vector<double>(3 * n), std::vector<double>(3 * n), std::vector<double>(n)};
    check(calor_read_boundary(d_, name.c_str(), b.points.data(), b.normals.data(), b.areas.data(), n));
    return b;
  }

  InterfaceQuality register_interface(const std::string& boundary, View centres, View areas, double tolerance = 0.0,
                                      bool allow_unmatched = false) {
    if (centres.size != 3 * areas.size)
      throw Error(CALOR_INVALID_ARGUMENT, "centres: holds " + std::to_string(centres.size) + " values, not 3 x " +
                                              std::to_string(areas.size) + " faces", "centres", "INVALID_ARGUMENT");
    InterfaceQuality q{};
    check(calor_register_interface(d_, boundary.c_str(), centres.data, areas.data, areas.size, tolerance,
                                   allow_unmatched ? 1 : 0, &q));
    return q;
  }

  StepResult step(double dt, const std::vector<Load>& loads, const StepOptions& o = {}) {
    std::vector<calor_load> c(loads.size());
    for (std::size_t i = 0; i < loads.size(); ++i) {
      const Load& l = loads[i];
      std::size_t n = l.kind == CALOR_LOAD_ROBIN ? l.h.size : l.kind == CALOR_LOAD_KEEP ? l.t_wall.size : l.q.size;
      const View* arrays[] = {&l.q, &l.h, &l.t_ref, &l.radiation};
      const char* names[] = {"q", "h", "t_ref", "radiation"};
      const bool used[][4] = {{false, false, false, false}, {true, false, false, false}, {false, true, true, false},
                              {true, true, true, false},    {true, true, true, true},    {true, true, true, true}};
      for (int k = 0; k < 4 && l.kind >= 0 && l.kind <= 5; ++k)
        if (used[l.kind][k] && arrays[k]->size != n) mismatch(i, names[k], arrays[k]->size, n);
      if (l.t_wall.data && l.t_wall.size != n) mismatch(i, "t_wall", l.t_wall.size, n);
      c[i] = calor_load{l.interface.c_str(), l.kind, n, l.q.data, l.h.data, l.t_ref.data, l.t_wall.data,
                        l.radiation.data};
    }
    calor_step_options co{o.tentative ? 1 : 0, o.request_id.c_str(), o.has_expected_time ? 1 : 0, o.expected_time,
                          o.timeout_s};
    StepResult r{};
    check(calor_step(d_, dt, c.data(), c.size(), &co, &r));
    return r;
  }

  // The interface's current wall temperatures [K], nothing advanced (calor_read_wall_temperatures).
  void wall_temperatures(const std::string& interface, MutView t_wall, double* time = nullptr) {
    check(calor_read_wall_temperatures(d_, interface.c_str(), t_wall.data, t_wall.size, time));
  }

  // This handle speaks for part `index` of `count` (calor_domain_set_part).
  void set_part(std::uint32_t index, std::uint32_t count) { check(calor_domain_set_part(d_, index, count)); }

  // Steps ask for the solid's response from now on (calor_domain_set_response).
  void set_response(bool on) { check(calor_domain_set_response(d_, on ? 1 : 0)); }

  // The acceleration of the following registrations (calor_domain_set_acceleration); nullptr: none.
  void set_acceleration(const calor_acceleration* acceleration) {
    check(calor_domain_set_acceleration(d_, acceleration));
  }

  // The exchange of the following registrations (calor_domain_set_exchange):
  // CALOR_EXCHANGE_ROBIN answers the fluxes with the daemon's Robin
  // coefficient, fluid_h [W/(m^2 K)] before one is measured (0: none).
  void set_exchange(calor_exchange_method method, double fluid_h = 0.0) {
    check(calor_domain_set_exchange(d_, method, fluid_h));
  }

  // The last step's exchange coefficients of the interface [W/(m^2 K)] (calor_step_exchange_h).
  void exchange_h(const std::string& interface, MutView h) {
    check(calor_step_exchange_h(d_, interface.c_str(), h.data, h.size));
  }

  // The last step's convergence of an accelerated interface, or of all
  // together for an empty name (calor_step_convergence).
  calor_convergence convergence(const std::string& interface = "") {
    calor_convergence c{};
    check(calor_step_convergence(d_, interface.empty() ? nullptr : interface.c_str(), &c));
    return c;
  }

  // The solid's conductances of the interface for a step of dt [s], nothing
  // applied (calor_domain_response) [W/(m^2 K)].
  void response(const std::string& interface, double dt, MutView h) {
    check(calor_domain_response(d_, interface.c_str(), dt, h.data, h.size));
  }

  // The last step's solid conductances of the interface [W/(m^2 K)] (calor_step_h_solid).
  void h_solid(const std::string& interface, MutView h) {
    check(calor_step_h_solid(d_, interface.c_str(), h.data, h.size));
  }

  void commit() { check(calor_commit(d_)); }
  void rollback() { check(calor_rollback(d_)); }

  std::vector<double> temperature() {
    std::vector<double> t(info().particles);
    check(calor_read_temperature(d_, t.data(), t.size()));
    return t;
  }
  std::vector<double> positions() {
    std::size_t n = info().particles;
    std::vector<double> p(3 * n);
    check(calor_read_positions(d_, p.data(), n));
    return p;
  }
  void set_temperature(View t) { check(calor_write_temperature(d_, t.data, t.size)); }

  ProbeValues probe(const std::string& name) {
    std::size_t n = 0;
    check(calor_probe_points(d_, name.c_str(), &n));
    ProbeValues p{std::vector<double>(n), std::vector<double>(3 * n), 0.0};
    check(calor_read_probe(d_, name.c_str(), p.values.data(), p.points.data(), n, &p.time));
    return p;
  }

  // Writes a snapshot ("" : "<id>.h5"); answers its simulated time [s].
  double snapshot(const std::string& name = "") {
    double t = 0.0;
    check(calor_snapshot(d_, name.c_str(), &t, nullptr));
    return t;
  }

 private:
  void check(calor_status s) const {
    if (s != CALOR_OK)
      detail::fail(s, d_, calor_domain_error_message, calor_domain_error_field, calor_domain_error_reason);
  }
  [[noreturn]] static void mismatch(std::size_t i, const char* what, std::size_t got, std::size_t n) {
    std::string field = "loads[" + std::to_string(i) + "]." + what;
    throw Error(CALOR_INVALID_ARGUMENT,
                field + ": holds " + std::to_string(got) + " values, the load's other arrays " + std::to_string(n),
                field, "INVALID_ARGUMENT");
  }
  calor_domain* d_ = nullptr;
};

class Client {
 public:
  // Connects (see calor_connect); throws calor::Error when no daemon answers.
  explicit Client(const std::string& address, const std::string& token = "", const std::string& ca_file = "",
                  double timeout_s = 0.0) {
    calor_status s = calor_connect(address.c_str(), token.c_str(), ca_file.c_str(), timeout_s, &c_);
    if (s != CALOR_OK) {
      Error e(s, calor_client_error_message(c_), calor_client_error_field(c_), calor_client_error_reason(c_));
      calor_client_free(c_);
      c_ = nullptr;
      throw e;
    }
  }
  Client(Client&& o) noexcept : c_(std::exchange(o.c_, nullptr)) {}
  Client& operator=(Client&& o) noexcept {
    if (this != &o) {
      calor_client_free(c_);
      c_ = std::exchange(o.c_, nullptr);
    }
    return *this;
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  ~Client() { calor_client_free(c_); }

  calor_client* get() const noexcept { return c_; }

  void set_retries(int retries, double wait_s) { check(calor_client_set_retries(c_, retries, wait_s)); }
  /* The caller's W3C trace context for the later calls ("" stops it): calor_client_set_trace_context. */
  void set_trace_context(const std::string& traceparent, const std::string& tracestate = "") {
    check(calor_client_set_trace_context(c_, traceparent.c_str(), tracestate.c_str()));
  }

  Domain create_domain(const std::string& scene_toml, calor_backend b = CALOR_BACKEND_DEFAULT,
                       calor_precision p = CALOR_PRECISION_DEFAULT) {
    calor_domain* d = nullptr;
    check(calor_domain_create(c_, scene_toml.c_str(), b, p, &d));
    return Domain(d);
  }
  Domain open_domain(const std::string& id) {
    calor_domain* d = nullptr;
    check(calor_domain_open(c_, id.c_str(), &d));
    return Domain(d);
  }
  Domain restore_domain(const std::string& snapshot, calor_backend b = CALOR_BACKEND_DEFAULT,
                        calor_precision p = CALOR_PRECISION_DEFAULT) {
    calor_domain* d = nullptr;
    check(calor_domain_restore(c_, snapshot.c_str(), b, p, &d));
    return Domain(d);
  }
  std::vector<std::string> domains() {
    calor_id_list* l = nullptr;
    check(calor_list_domains(c_, &l));
    std::vector<std::string> ids;
    for (std::size_t i = 0; i < calor_id_list_len(l); ++i) ids.emplace_back(calor_id_list_get(l, i));
    calor_id_list_free(l);
    return ids;
  }

 private:
  void check(calor_status s) const {
    if (s != CALOR_OK)
      detail::fail(s, c_, calor_client_error_message, calor_client_error_field, calor_client_error_reason);
  }
  calor_client* c_ = nullptr;
};

}  // namespace calor

#endif  // CALOR_HPP
