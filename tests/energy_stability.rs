//! Energy audits, explicit stability at the bound, subcycling, implicit
//! integrators at large steps, and f32 against f64.

mod common;
use common::*;

use calor::prelude::{BackendKind, CalorError, TimeStep};

/// Two materials in contact (steel and copper), flux into one face,
/// convection on the opposite one, a source in part of the copper.
fn multi_material(extra: &str) -> String {
    format!(
        "{}{}{}{}{}\
         [[boundary]]\nname = \"in\"\nbody = \"a\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 5.0e4\n\
         [[boundary]]\nname = \"out\"\nbody = \"b\"\nfaces = [\"x+\"]\ntype = \"convection\"\nheat_transfer_coefficient = 250.0\nambient_temperature = 290.0\n\
         [[source]]\nbody = \"b\"\npower_density = 2.0e6\nregion = {{ min = [0.2, 0.0, 0.0], max = [0.3, 0.1, 0.1] }}\n",
        numerics(0.01, extra),
        material("steel", 7850.0, 460.0, 45.0),
        material("copper", 8960.0, 385.0, 400.0),
        box_body("a", "steel", 300.0, [0.0, 0.0, 0.0], [0.2, 0.1, 0.1]),
        box_body("b", "copper", 350.0, [0.2, 0.0, 0.0], [0.4, 0.1, 0.1]),
    )
}

#[test]
fn energy_balance_multi_material_f64() {
    // Explicit: the closure conserves energy row by row and heat in is
    // accumulated from the same power the step uses, so the balance holds to
    // round-off: 1e-10 relative (the required bound).
    let mut d = domain(&multi_material("precision = \"f64\""));
    d.advance_to(200.0).unwrap();
    println!(
        "explicit multi-material: E = {:.9e}, Q = {:.9e}, error {:.2e}",
        d.thermal_energy(),
        d.heat_in(),
        d.energy_error()
    );
    assert!(d.heat_in().abs() > 1e3);
    assert!(d.energy_error() < 1e-10, "{}", d.energy_error());
    // Implicit: the balance error is the CG residual's sum; with a 1e-13
    // relative residual it stays below 1e-10 too.
    let mut d = domain(&multi_material(
        "precision = \"f64\"\nintegrator = \"implicit\"\ntime_step = 20.0\nsolver_tolerance = 1e-13",
    ));
    d.advance_to(200.0).unwrap();
    println!("implicit multi-material: error {:.2e}", d.energy_error());
    assert!(d.energy_error() < 1e-10, "{}", d.energy_error());
}

#[test]
fn energy_balance_f32_below_1e_6() {
    // f32 state with compensated updates: required below 1e-6 relative.
    let mut d = domain(&multi_material("precision = \"f32\""));
    d.advance_to(200.0).unwrap();
    println!("f32 multi-material: error {:.2e}", d.energy_error());
    assert!(d.energy_error() < 1e-6);
}

fn checkerboard(d: &calor::Domain, amp: f64) -> Vec<f64> {
    d.geometry()
        .cell
        .iter()
        .zip(&d.model().initial)
        .map(|(c, t0)| t0 + if (c[0] + c[1] + c[2]) % 2 == 0 { amp } else { -amp })
        .collect()
}

fn spread(t: &[f64]) -> f64 {
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    t.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max)
}

#[test]
fn explicit_at_0_99_of_the_bound_stays_bounded() {
    // The checkerboard is the lattice's fastest mode. Forward Euler at 0.99
    // of the Gershgorin bound has amplification |1 − dt λ| ≤ 1 for every
    // mode, so 10⁴ steps may not grow it: the spread must not exceed its
    // initial value, in a single material and across a 10⁴ conductivity ratio.
    for text in [
        format!(
            "{}{}{}",
            numerics(0.01, "precision = \"f64\""),
            material("m", 1000.0, 1000.0, 10.0),
            box_body("a", "m", 300.0, [0.0; 3], [0.08; 3])
        ),
        format!(
            "{}{}{}{}{}",
            numerics(0.01, "precision = \"f64\""),
            material("lo", 1000.0, 1000.0, 0.01),
            material("hi", 1000.0, 1000.0, 100.0),
            box_body("a", "lo", 300.0, [0.0; 3], [0.04, 0.08, 0.08]),
            box_body("b", "hi", 300.0, [0.04, 0.0, 0.0], [0.08, 0.08, 0.08])
        ),
    ] {
        let mut d = domain(&text);
        let t0 = checkerboard(&d, 1.0);
        d.set_temperature(&t0).unwrap();
        let dt = 0.99 * d.stepper().dt_bound;
        d.set_time_step(TimeStep::Fixed(dt)).unwrap();
        d.advance_to(1e4 * dt).unwrap();
        assert_eq!(d.steps(), 10_000);
        let t = d.temperature();
        assert!(t.iter().all(|x| x.is_finite()));
        println!("0.99 bound: spread {} → {}", spread(&t0), spread(&t));
        assert!(spread(&t) <= spread(&t0) * (1.0 + 1e-12));
    }
}

#[test]
fn a_step_above_the_bound_is_subcycled() {
    let text = format!(
        "{}{}{}",
        numerics(0.01, "precision = \"f64\""),
        material("m", 1000.0, 1000.0, 10.0),
        box_body("a", "m", 300.0, [0.0; 3], [0.08; 3])
    );
    let mut d = domain(&text);
    let bound = d.stepper().dt_bound;
    d.set_time_step(TimeStep::Fixed(5.0 * bound)).unwrap();
    let t0 = checkerboard(&d, 1.0);
    d.set_temperature(&t0).unwrap();
    d.advance_to(5.0 * bound).unwrap();
    // 5 / 0.9 → 6 substeps of 5/6 of the bound, never one step of 5×.
    assert_eq!(d.steps(), 6);
    assert!(spread(&d.temperature()) < spread(&t0));
    // One forward-Euler step of 5× the bound on the checkerboard would grow
    // it: a stepper told a bound 10× the true one takes the step whole.
    let mut b = calor::backend::create(BackendKind::Cpu, calor::scene::Precision::F64, d.model()).unwrap();
    b.set_temperature(&t0);
    let mut lying = calor::integrator::Stepper::new(&d.scene().numerics, 10.0 * bound);
    lying.requested = TimeStep::Fixed(5.0 * bound);
    let (mut time, mut st) = (0.0, calor::integrator::Clock::default());
    lying.advance(b.as_mut(), &mut time, 5.0 * bound, &mut st, &Default::default()).unwrap();
    assert_eq!(st.steps, 1);
    assert!(spread(&b.temperature()) > spread(&t0), "the unsafe step must be visible");
}

const FLUX_X0: &str =
    "[[boundary]]\nname = \"heated\"\nbody = \"slab\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n";

fn slab(extra: &str) -> String {
    format!(
        "{}{}{}{FLUX_X0}",
        numerics(0.025, extra),
        material("steel", 7850.0, 460.0, 45.0),
        box_body("slab", "steel", 300.0, [0.0; 3], [1.0, 0.1, 0.1])
    )
}

fn v1_err(d: &calor::Domain) -> f64 {
    let alpha = 45.0 / (7850.0 * 460.0);
    let t = d.time();
    let rise = v1(0.0, t, 1e4, 45.0, alpha, 1.0);
    (0..=40)
        .map(|i| {
            let x = i as f64 / 40.0;
            (at(d, [x, 0.05, 0.05]) - 300.0 - v1(x, t, 1e4, 45.0, alpha, 1.0)).abs() / rise
        })
        .fold(0.0, f64::max)
}

#[test]
fn implicit_at_1000_times_the_explicit_step() {
    // Backward Euler and Crank–Nicolson at 1000× the explicit bound on V1
    // to Fo = 0.5: stable, energy exact to the CG tolerance. Errors measured
    // (share of the heated-face rise at Fo = 0.5): with steps of 18 600 s
    // (three steps) BE 1.51 % and CN 3.93 % (CN's undamped high modes ring
    // at such steps); at 20× the bound BE 0.033 % and CN 0.013 % (CN is
    // second order in time, and there the space error of 0.013 % dominates).
    // Bounds: measured + 15 %.
    let alpha = 45.0 / (7850.0 * 460.0);
    let t_end = 0.5 / alpha;
    let mut report = Vec::new();
    for (integ, factor) in
        [("implicit", 1000.0), ("crank_nicolson", 1000.0), ("implicit", 20.0), ("crank_nicolson", 20.0)]
    {
        let mut d = domain(&slab(&format!("precision = \"f64\"\nintegrator = \"{integ}\"\nsolver_tolerance = 1e-12")));
        let dt = factor * d.stepper().dt_bound;
        d.set_time_step(TimeStep::Fixed(dt)).unwrap();
        d.advance_to(t_end).unwrap();
        let e = v1_err(&d);
        println!(
            "{integ} at {factor}× the bound (dt = {dt:.0} s): error {:.3} %, CG {} iterations, energy {:.1e}",
            100.0 * e,
            d.cg_iterations(),
            d.energy_error()
        );
        assert!(d.temperature().iter().all(|t| t.is_finite()));
        assert!(d.energy_error() < 1e-9);
        report.push(e);
    }
    assert!(report[0] < 0.0174 && report[1] < 0.0452, "{report:?}");
    assert!(report[2] < 3.8e-4 && report[3] < 1.5e-4 && report[3] < report[2], "{report:?}");
}

#[test]
fn non_convergence_is_an_error_with_the_residual_and_leaves_the_state() {
    let mut d = domain(&slab(
        "precision = \"f64\"\nintegrator = \"implicit\"\nsolver_tolerance = 1e-12\nsolver_max_iterations = 2",
    ));
    let before = d.temperature();
    d.set_time_step(TimeStep::Fixed(1000.0 * d.stepper().dt_bound)).unwrap();
    match d.advance_to(1e5) {
        Err(CalorError::SolverDiverged { iterations, residual, tolerance, time }) => {
            assert_eq!(iterations, 2);
            assert!(residual > tolerance && residual.is_finite());
            assert_eq!(time, 0.0);
        }
        other => panic!("expected SolverDiverged, got {:?}", other.map(|_| ())),
    }
    assert_eq!(d.time(), 0.0);
    assert_eq!(d.temperature(), before);
}

#[test]
fn f32_against_f64_after_1e5_steps_with_a_tiny_source() {
    // V5 with a source that raises T by 1e-6 K per step, far below f32's ulp
    // at 300 K (3e-5 K): a plain f32 state would not move at all. The
    // compensated state must follow f64: the increment itself is rounded to
    // f32 (2⁻²⁴ relative) and the same each step, so the drift stays below
    // 1e-6 of the rise (a bound with margin over that rounding).
    let run = |prec: &str| {
        let text = format!(
            "{}{}{}[[source]]\nbody = \"a\"\npower_density = 1.0\n",
            numerics(0.01, &format!("precision = \"{prec}\"")),
            material("m", 1000.0, 1000.0, 1.0),
            box_body("a", "m", 300.0, [0.0; 3], [0.04; 3])
        );
        let mut d = domain(&text);
        // ΔT per step = q‴ dt / (ρ c) = 1e-6 K with dt = 1 s.
        assert!(d.stepper().dt_bound > 1.0);
        d.set_time_step(TimeStep::Fixed(1.0)).unwrap();
        d.advance_to(1e5).unwrap();
        assert_eq!(d.steps(), 100_000);
        d.temperature()
    };
    let (t32, t64) = (run("f32"), run("f64"));
    let rise = 0.1;
    let exact = 300.0 + rise;
    let drift = max_abs_diff(&t32, &t64);
    println!(
        "f32 vs f64 after 1e5 steps: rise {rise} K, drift {drift:.3e} K, f64 error {:.3e} K",
        (t64[0] - exact).abs()
    );
    assert!((t64[0] - exact).abs() < 1e-9);
    assert!(drift < 1e-6 * rise, "drift {drift}");
}
