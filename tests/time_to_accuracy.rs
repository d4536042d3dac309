//! `calor bench --time-to-accuracy` end to end, as a user runs it: real
//! `calor run` processes of the seed cube and, with OpenFOAM (Debian's
//! `openfoam`, whose environment the test sources), real blockMesh and
//! laplacianFoam runs of the same cube. A small sweep: this checks the
//! machinery and the scores, not the timings (those are benchmarks, in
//! docs/performance.md). Without OpenFOAM the OpenFOAM half is skipped,
//! unless CALOR_REQUIRE_OPENFOAM=1 (set in CI).

mod common;

use std::process::Command;

#[test]
fn the_seed_cube_is_scored_against_its_exact_series_for_both_codes() {
    let required = std::env::var("CALOR_REQUIRE_OPENFOAM").as_deref() == Ok("1");
    let bashrc = common::foam_bashrc();
    assert!(!(required && bashrc.is_none()), "CALOR_REQUIRE_OPENFOAM=1 but OpenFOAM is not installed");
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("tta.json");
    let calor = env!("CARGO_BIN_EXE_calor");
    let cmd = format!(
        "{}exec '{calor}' bench --time-to-accuracy --resolutions 12,16 --integrator explicit,rkl2 \
         --foam-cells 10 --foam-steps 50 --runs 1 --targets 0.05 --json '{}'",
        bashrc.as_ref().map(|b| format!("source '{b}' >/dev/null 2>&1; ")).unwrap_or_default(),
        json.display()
    );
    let out = Command::new("bash").arg("-c").arg(&cmd).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let of = |code: &str| rows.iter().filter(|r| r["code"] == code).collect::<Vec<_>>();
    let calor_rows = of("calor");
    assert_eq!(calor_rows.len(), 4, "{text}");
    for r in &calor_rows {
        let errors: Vec<f64> = r["errors"].as_array().unwrap().iter().map(|e| e.as_f64().unwrap()).collect();
        assert_eq!(errors.len(), 4);
        // The seed cube at L/12 and L/16: the spatial error at Fo 0.01 is
        // 2–4 % (second order from 0.505 % at L/40), and it falls with time
        // (Fo 0.5 within 0.3 %). A wrong exact solution, probe or time
        // would be off by the rise itself.
        assert!(errors[0] > 0.005 && errors[0] < 0.06, "{r}");
        assert!(errors[3] < 0.003, "{r}");
        assert!(r["seconds"].as_f64().unwrap() > 0.0 && r["steps"].as_u64().unwrap() > 0);
    }
    // RKL2 takes fewer steps and applications than explicit at each spacing.
    for n in ["L/12", "L/16"] {
        let get = |integ: &str| {
            calor_rows.iter().find(|r| r["label"].as_str().unwrap().starts_with(&format!("{n} {integ} "))).unwrap()
        };
        let (e, k) = (get("explicit"), get("rkl2"));
        assert!(k["applications"].as_u64() < e["applications"].as_u64(), "{e} {k}");
    }
    if bashrc.is_none() {
        eprintln!("skipped the OpenFOAM half: OpenFOAM is not installed");
        return;
    }
    let foam = of("openfoam");
    assert_eq!(foam.len(), 1, "{text}");
    let errors: Vec<f64> = foam[0]["errors"].as_array().unwrap().iter().map(|e| e.as_f64().unwrap()).collect();
    // 10³ cells, 50 Crank–Nicolson steps of 802 s: one step to the first
    // output, so a large time error there (measured 8 % at 12³); at Fo 0.5
    // the spatial error of 10 cells, second order from 0.03 % at 24³.
    assert_eq!(errors.len(), 4);
    assert!(errors[0] > 0.01 && errors[0] < 0.3, "{errors:?}");
    assert!(errors[3] < 0.005, "{errors:?}");
    assert!(text.contains("within 5.00 %"), "{text}");
}
