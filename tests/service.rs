//! End-to-end tests of `calor serve`: the real daemon on a loopback port,
//! driven over a real socket by the generated tonic client.

mod common;

use std::time::Duration;

use calor::service::proto::{self, interface_load::Values, FluxValues, RobinValues};
use common::daemon::{dir, field, flux, slab, slab_scene, status_bytes, step, Daemon};
use tonic::{Code, Request};
use tonic_types::StatusExt;

use common::daemon::Client;

fn wall(r: &proto::StepResponse) -> Vec<u64> {
    r.temperatures[0].t_wall.iter().map(|t| t.to_bits()).collect()
}

#[tokio::test(flavor = "multi_thread")]
async fn tentative_steps_repeat_bit_for_bit_commit_and_roll_back() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let (id, n) = slab(&mut c, &slab_scene(0.05, 0.02, 0.02, 0.005)).await;
    let q1 = vec![2e4; n];
    let q2: Vec<f64> = (0..n).map(|i| 1e4 + 100.0 * i as f64).collect();
    let a = c.step(step(&id, 2.0, true, q1.clone())).await.unwrap().into_inner();
    let b = c.step(step(&id, 2.0, true, q1.clone())).await.unwrap().into_inner();
    assert_eq!(wall(&a), wall(&b), "the same input gives the same output, bit for bit");
    assert_eq!((a.time, b.time), (2.0, 2.0), "a repeated tentative step restarts from the committed state");
    let e = a.energy.unwrap();
    // The only boundary with heat is the interface: what entered is what was sent
    // (mapping conserves to rounding), and the solid's energy change matches (f64, explicit).
    assert!((e.heat_in - e.interface_heat).abs() < 1e-10 * e.heat_in, "{e:?}");
    assert!(e.step_error < 1e-10 && e.total_error < 1e-10, "{e:?}");
    assert!(a.substeps > 1 && a.temperatures[0].t_wall.iter().all(|t| *t > 300.0));
    let other = c.step(step(&id, 2.0, true, q2.clone())).await.unwrap().into_inner();
    assert_ne!(wall(&other), wall(&a));
    // A plain step while one is pending is out of order.
    let err = c.step(step(&id, 2.0, false, q1.clone())).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "{err:?}");
    let info = c
        .rollback(proto::RollbackRequest { domain_id: id.clone(), part: None })
        .await
        .unwrap()
        .into_inner()
        .domain
        .unwrap();
    assert!(!info.pending && info.time == 0.0 && info.steps == 0, "{info:?}");
    let (t, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    assert!(t.iter().all(|&v| v == 300.0), "rollback restores the initial field exactly");
    let again = c.step(step(&id, 2.0, true, q1.clone())).await.unwrap().into_inner();
    assert_eq!(wall(&again), wall(&a));
    let info = c
        .commit(proto::CommitRequest { domain_id: id.clone(), part: None })
        .await
        .unwrap()
        .into_inner()
        .domain
        .unwrap();
    assert!(!info.pending && info.time == 2.0 && info.committed_time == 2.0, "{info:?}");
    // A retried commit answers as the applied one did.
    let retried = c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap().into_inner();
    assert_eq!(retried.domain.unwrap(), info);
    // Committed: a rollback now has nothing to undo.
    let info = c
        .rollback(proto::RollbackRequest { domain_id: id.clone(), part: None })
        .await
        .unwrap()
        .into_inner()
        .domain
        .unwrap();
    assert_eq!(info.time, 2.0);
    // A plain step commits itself; Robin loads work the same way.
    let robin = proto::InterfaceLoad {
        interface: "wet".into(),
        values: Some(Values::Robin(RobinValues { h: vec![500.0; n], t_ref: vec![900.0; n] })),
    };
    let r = c
        .step(proto::StepRequest {
            domain_id: id.clone(),
            dt: 1.0,
            tentative: false,
            loads: vec![robin],
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert!(r.time == 3.0 && !r.tentative && r.energy.unwrap().interface_heat == 0.0);
    let t3 = r.temperatures[0].t_wall.clone();
    // An interface left out keeps its loads: the next step continues the Robin heating.
    let r = c
        .step(proto::StepRequest {
            domain_id: id.clone(),
            dt: 1.0,
            tentative: false,
            loads: vec![],
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert!(r.temperatures[0].t_wall.iter().zip(&t3).all(|(a, b)| a > b));
    let list = c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner();
    assert_eq!(list.domains.len(), 1);
    assert_eq!(list.domains[0].interfaces, vec!["wet".to_string()]);
    let freed = c.delete_domain(proto::DeleteDomainRequest { domain_id: id.clone() }).await.unwrap().into_inner();
    assert!(freed.freed_bytes > 0);
    let err = c.step(step(&id, 1.0, false, q1)).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound);
}

#[tokio::test(flavor = "multi_thread")]
async fn a_heater_in_time_beside_a_coupled_face_steps_tentatively_and_balances() {
    // The slab's x- face holds a heater switched on at 1 s (a step table)
    // while a flow code couples x+: a tentative step across the switch
    // repeats bit for bit, and the heat in is the interface's plus exactly
    // the table's, q A over the second it was on.
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let heater = "[[boundary]]\nname = \"heater\"\nbody = \"wall\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\n\
                  heat_flux = { time = [0.0, 1.0], value = [0.0, 1.0e4], interpolation = \"step\" }\n";
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005).replace("[[probe]]", &format!("{heater}[[probe]]"));
    let (id, n) = slab(&mut c, &scene).await;
    let a = c.step(step(&id, 2.0, true, vec![2e4; n])).await.unwrap().into_inner();
    let b = c.step(step(&id, 2.0, true, vec![2e4; n])).await.unwrap().into_inner();
    assert_eq!(wall(&a), wall(&b), "a repeated tentative step across the switch gives the same output");
    let e = a.energy.unwrap();
    let (interface, table) = (2e4 * 0.02 * 0.02 * 2.0, 1e4 * 0.02 * 0.02 * 1.0);
    assert!((e.interface_heat - interface).abs() < 1e-10 * interface, "{e:?}");
    assert!((e.heat_in - interface - table).abs() < 1e-10 * table, "{e:?}");
    assert!(e.step_error < 1e-10 && e.total_error < 1e-10, "{e:?}");
    c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap();
    // The next step has the heater on throughout.
    let r = c.step(step(&id, 1.0, false, vec![0.0; n])).await.unwrap().into_inner();
    let e = r.energy.unwrap();
    assert!((e.heat_in - 1e4 * 0.02 * 0.02).abs() < 1e-10, "{e:?}");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_radiating_wall_beside_a_coupled_face_steps_tentatively_and_balances() {
    // The slab's x- face radiates to surroundings at 1500 K (ε = 0.9) while
    // a flow code couples x+: a repeated tentative step gives the same
    // output bit for bit, the balance holds with the radiative heat in it,
    // and that heat is what the wall's own law gives: between ε σ
    // (T_sur⁴ − T_w⁴) A at the walls' start and end temperatures.
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let hot = "[[boundary]]\nname = \"hot\"\nbody = \"wall\"\nfaces = [\"x-\"]\ntype = \"radiation\"\n\
               emissivity = 0.9\nsurroundings_temperature = 1500.0\n";
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005).replace("[[probe]]", &format!("{hot}[[probe]]"));
    let (id, n) = slab(&mut c, &scene).await;
    let a = c.step(step(&id, 2.0, true, vec![2e4; n])).await.unwrap().into_inner();
    let b = c.step(step(&id, 2.0, true, vec![2e4; n])).await.unwrap().into_inner();
    assert_eq!(wall(&a), wall(&b), "a repeated tentative step gives the same output");
    let e = a.energy.unwrap();
    let interface = 2e4 * 0.02 * 0.02 * 2.0;
    assert!((e.interface_heat - interface).abs() < 1e-10 * interface, "{e:?}");
    assert!(e.step_error < 1e-10 && e.total_error < 1e-10, "{e:?}");
    // The slab starts at 300 K: over 2 s its x- wall stays far below
    // 1500 K, so the radiative heat is close to ε σ (1500⁴ − T_w⁴) A 2 s.
    let sigma = 5.670374419e-8;
    let (upper, lower) =
        (0.9 * sigma * (1500f64.powi(4) - 300f64.powi(4)), 0.9 * sigma * (1500f64.powi(4) - 400f64.powi(4)));
    let radiated = (e.heat_in - interface) / (0.02 * 0.02 * 2.0);
    println!("radiated {radiated:.1} W/m², between {lower:.1} and {upper:.1}");
    assert!(radiated < upper && radiated > lower, "{radiated} W/m² not in [{lower}, {upper}]");
    c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap();
    let r = c.step(step(&id, 2.0, false, vec![2e4; n])).await.unwrap().into_inner();
    let e = r.energy.unwrap();
    assert!(e.step_error < 1e-10 && e.total_error < 1e-10, "{e:?}");
}

/// A step on `wet` with `values`.
fn loaded(id: &str, dt: f64, tentative: bool, values: Values) -> proto::StepRequest {
    let loads = vec![proto::InterfaceLoad { interface: "wet".into(), values: Some(values) }];
    proto::StepRequest { domain_id: id.into(), dt, tentative, loads, ..Default::default() }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_flow_code_sends_radiation_as_a_net_flux_or_as_an_irradiation_the_wall_emits_against() {
    // The slab's coupled x+ face has an emissivity table. Sent convection
    // (h = 40, T_ref = 600 K) and an irradiation G = σ 1500⁴, the daemon's
    // domain is the scene's convection_radiation wall with those values,
    // stepped in-process: the same fields bit for bit after a repeated
    // tentative step, a commit and a plain step, and the radiative heat the
    // energy balance reports is that wall's (Domain::radiated_heat), in the
    // balance. A net radiative flux is a flux of q + q_radiative, bit for
    // bit, reported as radiative heat. Bad radiation loads name the field
    // and change nothing.
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let eps = "{ temperature = [300.0, 1500.0], value = [0.6, 0.9] }";
    let base = slab_scene(0.05, 0.02, 0.02, 0.005);
    let coupled = base.replace("type = \"coupled\"\n", &format!("type = \"coupled\"\nemissivity = {eps}\n"));
    let scene = base.replace(
        "type = \"coupled\"\n",
        &format!(
            "type = \"convection_radiation\"\nheat_transfer_coefficient = 40.0\nambient_temperature = 600.0\n\
             emissivity = {eps}\nsurroundings_temperature = 1500.0\n"
        ),
    );
    let mut own = calor::Domain::new(calor::Scene::parse(&scene, d.path()).unwrap(), None, None).unwrap();
    let (id, n) = slab(&mut c, &coupled).await;
    let g = 5.670374419e-8 * 1500f64.powi(4);
    let irradiation = |h: f64| {
        Values::Irradiation(proto::IrradiationValues {
            q: vec![0.0; n],
            h: vec![h; n],
            t_ref: vec![600.0; n],
            irradiation: vec![g; n],
        })
    };
    let a = c.step(loaded(&id, 2.0, true, irradiation(40.0))).await.unwrap().into_inner();
    let b = c.step(loaded(&id, 2.0, true, irradiation(40.0))).await.unwrap().into_inner();
    assert_eq!(wall(&a), wall(&b), "a repeated tentative step gives the same output");
    c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap();
    own.advance_to(2.0).unwrap();
    let q0 = own.radiated_heat("wet").unwrap();
    let e = a.energy.unwrap();
    assert!(q0 > 0.0 && (e.radiative_heat - q0).abs() <= 1e-12 * q0, "{e:?} vs {q0} J");
    assert!(e.step_error < 1e-10 && e.interface_heat == 0.0, "{e:?}");
    let r = c.step(loaded(&id, 2.0, false, irradiation(40.0))).await.unwrap().into_inner();
    own.advance_to(4.0).unwrap();
    let e = r.energy.unwrap();
    let q1 = own.radiated_heat("wet").unwrap() - q0;
    println!(
        "irradiated: {:.3} J radiative of {:.3} J in the step; the scene's wall {q1:.3} J",
        e.radiative_heat, e.heat_in
    );
    assert!((e.radiative_heat - q1).abs() <= 1e-12 * q1 && e.step_error < 1e-10, "{e:?} vs {q1} J");
    let (t, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    let same = t.iter().zip(own.temperature()).all(|(a, b)| a.to_bits() == b.to_bits());
    assert!(same, "the irradiated coupled wall is the scene's radiating wall, bit for bit");

    // A net radiative flux: the flux q + q_radiative, and its heat reported.
    let (flat, m) = slab(&mut c, &base).await;
    let radiative = |q: f64, r: f64| {
        Values::RadiativeFlux(proto::RadiativeFluxValues {
            q: vec![q; m],
            h: vec![0.0; m],
            t_ref: vec![300.0; m],
            q_radiative: vec![r; m],
        })
    };
    let (plain, _) = slab(&mut c, &base).await;
    let r = c.step(loaded(&flat, 2.0, false, radiative(1e4, 5e3))).await.unwrap().into_inner();
    c.step(step(&plain, 2.0, false, vec![1.5e4; m])).await.unwrap();
    let e = r.energy.unwrap();
    let area_dt = 0.02 * 0.02 * 2.0;
    assert!((e.radiative_heat - 5e3 * area_dt).abs() < 1e-12 * e.radiative_heat, "{e:?}");
    assert!((e.interface_heat - 1.5e4 * area_dt).abs() < 1e-12 * e.interface_heat, "{e:?}");
    let ((tf, _), (tp, _)) = (
        field(&mut c, &flat, proto::Field::Temperature, 0).await,
        field(&mut c, &plain, proto::Field::Temperature, 0).await,
    );
    assert_eq!(tf, tp, "a net radiative flux is a flux");

    // Refusals name the field; nothing changes.
    let mut bad_g = irradiation(40.0);
    if let Values::Irradiation(v) = &mut bad_g {
        v.irradiation[2] = -1.0;
    }
    let mut short = radiative(1e4, 5e3);
    if let Values::RadiativeFlux(v) = &mut short {
        v.q_radiative.pop();
    }
    let cases = [
        (loaded(&flat, 2.0, false, irradiation(40.0)), "loads[0].irradiation", "declares no emissivity"),
        (loaded(&id, 2.0, false, bad_g), "loads[0].irradiation.irradiation[2]", "irradiation >= 0"),
        (loaded(&flat, 2.0, false, short), "loads[0].radiative_flux.q_radiative", "values for"),
    ];
    for (req, field_name, reason) in cases {
        let target = req.domain_id.clone();
        let (before, _) = field(&mut c, &target, proto::Field::Temperature, 0).await;
        let e = c.step(req).await.unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
        let v = e.get_details_bad_request().expect("a bad request");
        assert_eq!(v.field_violations[0].field, field_name, "{e:?}");
        assert!(e.message().contains(reason), "{}", e.message());
        assert_eq!(field(&mut c, &target, proto::Field::Temperature, 0).await.0, before, "{field_name}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_input_names_the_field_and_leaves_the_state_untouched() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &["--max-particles", "5000"]);
    let mut c = daemon.client().await;
    let (id, n) = slab(&mut c, &slab_scene(0.05, 0.02, 0.02, 0.005)).await;
    c.step(step(&id, 1.0, false, vec![1e4; n])).await.unwrap();
    let (before, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    let mut nan = vec![1e4; n];
    nan[3] = f64::NAN;
    let mut inf = vec![1e4; n];
    inf[0] = f64::INFINITY;
    let cases: Vec<(proto::StepRequest, Code, &str)> = vec![
        (step(&id, 1.0, false, vec![1e4; n - 1]), Code::InvalidArgument, "loads[0].flux.q"),
        (step(&id, 1.0, false, nan), Code::InvalidArgument, "loads[0].flux.q[3]"),
        (step(&id, 1.0, true, inf), Code::InvalidArgument, "loads[0].flux.q[0]"),
        (step(&id, 0.0, false, vec![1e4; n]), Code::InvalidArgument, "dt"),
        (step(&id, -1.0, false, vec![1e4; n]), Code::InvalidArgument, "dt"),
        (step(&id, f64::NAN, false, vec![1e4; n]), Code::InvalidArgument, "dt"),
        // 10¹² s is about 7·10¹¹ explicit steps: refused, not run for days.
        (step(&id, 1e12, false, vec![1e4; n]), Code::ResourceExhausted, "--max-substeps"),
        (step("d-nope", 1.0, false, vec![1e4; n]), Code::NotFound, "domain `d-nope`"),
        (
            proto::StepRequest {
                domain_id: id.clone(),
                dt: 1.0,
                tentative: false,
                loads: vec![proto::InterfaceLoad {
                    interface: "dry".into(),
                    values: Some(Values::Flux(FluxValues { q: vec![1.0; n] })),
                }],
                ..Default::default()
            },
            Code::NotFound,
            "interface `dry`",
        ),
        (
            proto::StepRequest {
                domain_id: id.clone(),
                dt: 1.0,
                tentative: false,
                loads: vec![proto::InterfaceLoad {
                    interface: "wet".into(),
                    values: Some(Values::Robin(RobinValues { h: vec![-1.0; n], t_ref: vec![400.0; n] })),
                }],
                ..Default::default()
            },
            Code::InvalidArgument,
            "loads[0].robin.h[0]",
        ),
        (
            proto::StepRequest {
                domain_id: id.clone(),
                dt: 1.0,
                tentative: false,
                loads: vec![proto::InterfaceLoad { interface: "wet".into(), values: None }],
                ..Default::default()
            },
            Code::InvalidArgument,
            "loads[0]",
        ),
    ];
    for (req, code, field_name) in cases {
        let e = c.step(req).await.unwrap_err();
        assert_eq!(e.code(), code, "{e:?}");
        assert!(e.message().contains(field_name), "{:?} should name {field_name}", e.message());
    }
    // Interface registration: odd lengths, bad areas, faces off the wall.
    let base = proto::RegisterInterfaceRequest {
        domain_id: id.clone(),
        boundary: "wet".into(),
        centres: vec![0.05, 0.01, 0.01],
        areas: vec![4e-4],
        ..Default::default()
    };
    for (req, code, name) in [
        (
            proto::RegisterInterfaceRequest { centres: vec![0.05, 0.01], ..base.clone() },
            Code::InvalidArgument,
            "centres",
        ),
        (proto::RegisterInterfaceRequest { areas: vec![0.0], ..base.clone() }, Code::InvalidArgument, "areas[0]"),
        (proto::RegisterInterfaceRequest { areas: vec![], ..base.clone() }, Code::InvalidArgument, "areas"),
        (
            proto::RegisterInterfaceRequest { centres: vec![0.5, 0.01, 0.01], ..base.clone() },
            Code::InvalidArgument,
            "centres[0]",
        ),
        (proto::RegisterInterfaceRequest { boundary: "dry".into(), ..base.clone() }, Code::NotFound, "dry"),
        (proto::RegisterInterfaceRequest { domain_id: "dz".into(), ..base.clone() }, Code::NotFound, "dz"),
    ] {
        let e = c.register_interface(req).await.unwrap_err();
        assert_eq!(e.code(), code, "{e:?}");
        assert!(e.message().contains(name), "{:?} should name {name}", e.message());
        // The details say the same, machine-readably (google.rpc).
        let details = e.get_error_details();
        let info = details.error_info().expect("every error carries an ErrorInfo");
        assert_eq!(info.domain, "calor.v1");
        match code {
            Code::InvalidArgument => {
                assert_eq!(info.reason, "INVALID_ARGUMENT");
                let v = &details.bad_request().expect("a FieldViolation").field_violations[0];
                assert!(v.field.contains(name), "{v:?} should name {name}");
            }
            Code::NotFound => {
                assert_eq!(info.reason, "NOT_FOUND");
                let r = details.resource_info().expect("a ResourceInfo");
                assert!(r.resource_name.contains(name), "{r:?}");
            }
            _ => {}
        }
    }
    // Scenes that fail validation, and the particle limit.
    let e = c
        .create_domain(proto::CreateDomainRequest {
            scene_toml: slab_scene(0.05, 0.02, 0.02, 0.005).replace("spacing = 0.005", "spacing = -1.0"),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("spacing"), "{}", e.message());
    let e = c
        .create_domain(proto::CreateDomainRequest {
            scene_toml: slab_scene(0.2, 0.1, 0.1, 0.005),
            backend: 9,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert!(e.code() == Code::InvalidArgument && e.message().contains("backend"), "{e:?}");
    let e = c
        .create_domain(proto::CreateDomainRequest {
            scene_toml: slab_scene(0.2, 0.1, 0.1, 0.005),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
    assert!(e.message().contains("--max-particles"), "{}", e.message());
    // A remote scene may not name files outside the daemon's folder, checked
    // from the text alone: an existing and a missing outside file get the
    // same answer, and no answer names the daemon's own folder.
    let folder = std::fs::canonicalize(d.path()).unwrap().display().to_string();
    let mut said = Vec::new();
    for path in ["/etc/passwd", "/etc/no-such-file", "../outside.stl", "missing.stl"] {
        let stl = format!(
            "{}{}[[body]]\nname = \"wall\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"stl\", path = \"PATH\" }}\n",
            common::numerics(0.005, ""),
            common::material("steel", 7800.0, 500.0, 20.0)
        )
        .replace("PATH", path);
        let e =
            c.create_domain(proto::CreateDomainRequest { scene_toml: stl, ..Default::default() }).await.unwrap_err();
        assert!(e.code() == Code::InvalidArgument && e.message().contains("body[0]] `shape.path`"), "{e:?}");
        assert!(!e.message().contains(&folder) && e.message().contains(path), "{e:?}");
        said.push(e.message().replace(path, "PATH"));
    }
    assert_eq!(said[0], said[1], "the answer tells whether a host file exists");
    assert!(said[3].contains("no file `PATH`"), "{}", said[3]);
    // None of it touched the domain.
    let (after, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    assert_eq!(
        before.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        after.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    let info = c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner().domains;
    assert_eq!(info.len(), 1);
    assert!(info[0].time == 1.0 && !info[0].pending, "{:?}", info[0]);
}

#[tokio::test(flavor = "multi_thread")]
async fn fields_stream_in_chunks_under_the_message_limit() {
    let d = dir();
    // 64 KiB messages: 7 680 doubles per chunk.
    let daemon = Daemon::start(d.path(), &["--max-message", "65536"]);
    let mut c = daemon.client().await;
    let (id, _) = slab(&mut c, &slab_scene(0.1, 0.05, 0.05, 0.0025)).await;
    let (t, chunks) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    assert_eq!(t.len(), 40 * 20 * 20);
    assert_eq!(chunks, t.len().div_ceil(7680), "{chunks} chunks");
    let (x, chunks) = field(&mut c, &id, proto::Field::Position, 2000).await;
    assert_eq!((x.len(), chunks), (3 * t.len(), 24));
    // Write a field back in chunks, read it again.
    let new: Vec<f64> = (0..t.len()).map(|i| 300.0 + x[3 * i] * 100.0).collect();
    let total = new.len() as u64;
    let chunks: Vec<proto::WriteFieldRequest> = new
        .chunks(5000)
        .enumerate()
        .map(|(k, v)| proto::WriteFieldRequest {
            domain_id: id.clone(),
            field: proto::Field::Temperature as i32,
            offset: (k * 5000) as u64,
            total,
            values: v.to_vec(),
        })
        .collect();
    let w = c.write_field(tokio_stream::iter(chunks.clone())).await.unwrap().into_inner();
    assert_eq!(w.values, total);
    assert_eq!(field(&mut c, &id, proto::Field::Temperature, 0).await.0, new);
    // Out-of-order chunks and a short field are refused, and change nothing.
    let mut bad = chunks.clone();
    bad.swap(1, 2);
    let e = c.write_field(tokio_stream::iter(bad)).await.unwrap_err();
    assert!(e.code() == Code::InvalidArgument && e.message().contains("chunk[1].offset"), "{e:?}");
    let short: Vec<proto::WriteFieldRequest> = chunks[..2].to_vec();
    let e = c.write_field(tokio_stream::iter(short)).await.unwrap_err();
    assert!(e.code() == Code::InvalidArgument && e.message().contains("received"), "{e:?}");
    let mut nan = chunks.clone();
    nan[3].values[7] = f64::NAN;
    let e = c.write_field(tokio_stream::iter(nan)).await.unwrap_err();
    assert!(e.code() == Code::InvalidArgument && e.message().contains("temperature[15007]"), "{e:?}");
    // Temperatures are absolute: 0 K and below are refused like NaN.
    for v in [0.0, -5.0] {
        let mut cold = chunks.clone();
        cold[1].values[2] = v;
        let e = c.write_field(tokio_stream::iter(cold)).await.unwrap_err();
        assert!(e.code() == Code::InvalidArgument && e.message().contains("temperature[5002]"), "{v}: {e:?}");
        assert!(e.message().contains("> 0 K"), "{e:?}");
    }
    assert_eq!(field(&mut c, &id, proto::Field::Temperature, 0).await.0, new);
    // Probes.
    let p = c.read_probes(proto::ReadProbesRequest { domain_id: id.clone() }).await.unwrap().into_inner();
    assert_eq!(p.probes[0].name, "axis");
    assert!((p.probes[0].values[0] - (300.0 + 0.05 * 100.0)).abs() < 1e-9, "{:?}", p.probes);
}

#[tokio::test(flavor = "multi_thread")]
async fn a_step_past_its_deadline_or_dropped_by_its_client_leaves_the_committed_state() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let (id, n) = slab(&mut c, &slab_scene(0.2, 0.1, 0.1, 0.005)).await;
    c.step(step(&id, 1.0, false, vec![1e4; n])).await.unwrap();
    let (committed, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    // About 4 000 explicit steps on 16 000 particles: seconds, far past the deadline.
    let mut r = Request::new(step(&id, 5e3, false, vec![5e4; n]));
    r.set_timeout(Duration::from_millis(200));
    let e = c.step(r).await.unwrap_err();
    assert!(matches!(e.code(), Code::DeadlineExceeded | Code::Cancelled), "{e:?}");
    // The read waits for the step's worker (one domain, one lock), which rolls back.
    let (after, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    assert!(committed == after, "the abandoned step was rolled back");
    let info = &c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner().domains[0];
    assert!(info.time == 1.0 && !info.pending, "{info:?}");
    // A client that goes away in the middle of a step (its call dropped: the
    // stream is reset) leaves the committed state too.
    let (mut c3, id3) = (c.clone(), id.clone());
    let call = tokio::spawn(async move { c3.step(step(&id3, 5e3, false, vec![5e4; n])).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    call.abort();
    assert!(call.await.unwrap_err().is_cancelled());
    assert!(field(&mut c, &id, proto::Field::Temperature, 0).await.0 == committed);
    // A tentative step abandoned to its deadline is rolled back too.
    let mut r = Request::new(step(&id, 5e3, true, vec![5e4; n]));
    r.set_timeout(Duration::from_millis(200));
    assert!(c.step(r).await.is_err());
    assert!(field(&mut c, &id, proto::Field::Temperature, 0).await.0 == committed);
    let info = &c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner().domains[0];
    assert!(info.time == 1.0 && !info.pending, "{info:?}");
}

#[tokio::test(flavor = "multi_thread")]
async fn two_clients_step_two_domains_at_once() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let (mut a, mut b) = (daemon.client().await, daemon.client().await);
    let scene = slab_scene(0.1, 0.05, 0.05, 0.005);
    let (ia, n) = slab(&mut a, &scene).await;
    let (ib, _) = slab(&mut b, &scene).await;
    let run = |mut c: Client, id: String, q: f64| async move {
        let mut last = Vec::new();
        for _ in 0..4 {
            last =
                c.step(step(&id, 50.0, false, vec![q; n])).await.unwrap().into_inner().temperatures[0].t_wall.clone();
        }
        last
    };
    let (ta, tb) = tokio::join!(run(a.clone(), ia, 1e4), run(b.clone(), ib.clone(), 3e4));
    // Each domain saw only its own loads: the rise is linear in q.
    for (x, y) in ta.iter().zip(&tb) {
        assert!(((y - 300.0) - 3.0 * (x - 300.0)).abs() < 1e-9 * (y - 300.0), "{x} {y}");
    }
    // And equals what one client alone gets.
    let (ic, _) = slab(&mut a, &scene).await;
    let tc = run(a.clone(), ic.clone(), 3e4).await;
    assert_eq!(tb, tc);
    // A long step (seconds) on one domain does not hold up a short one on another...
    let (il, nl) = slab(&mut b, &slab_scene(0.2, 0.1, 0.1, 0.005)).await;
    let mut bl = b.clone();
    let il2 = il.clone();
    let long = tokio::spawn(async move { bl.step(step(&il2, 5e3, false, vec![1e4; nl])).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    let short = a.step(step(&ic, 50.0, false, vec![1e4; n])).await.unwrap().into_inner();
    assert!(short.time == 250.0 && !long.is_finished(), "the short step waited for the long one");
    // ...while a second step on the same domain waits for the first and starts where it ended.
    let second = b.step(step(&il, 50.0, false, vec![1e4; nl])).await.unwrap().into_inner();
    let first = long.await.unwrap().unwrap().into_inner();
    assert_eq!((first.time, second.time), (5e3, 5e3 + 50.0));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_token_is_required_when_set_and_health_and_reflection_answer() {
    let d = dir();
    let token = d.path().join("token");
    std::fs::write(&token, "s3cret-token\n").unwrap();
    let daemon = Daemon::start(d.path(), &["--token-file", token.to_str().unwrap()]);
    let mut plain = daemon.client().await;
    let e = plain.list_domains(proto::ListDomainsRequest::default()).await.unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated);
    let mut r = Request::new(proto::ListDomainsRequest::default());
    r.metadata_mut().insert("authorization", "Bearer wrong".parse().unwrap());
    assert_eq!(plain.list_domains(r).await.unwrap_err().code(), Code::Unauthenticated);
    let mut r = Request::new(proto::ListDomainsRequest::default());
    r.metadata_mut().insert("authorization", "Bearer s3cret-token".parse().unwrap());
    assert!(plain.list_domains(r).await.unwrap().into_inner().domains.is_empty());
    // Health and reflection need no token.
    let ch = tonic::transport::Channel::from_shared(daemon.url()).unwrap().connect().await.unwrap();
    let mut h = tonic_health::pb::health_client::HealthClient::new(ch.clone());
    let s = h
        .check(tonic_health::pb::HealthCheckRequest { service: "calor.v1.CalorService".into() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(s.status, tonic_health::pb::health_check_response::ServingStatus::Serving as i32);
    use tonic_reflection::pb::v1alpha::{
        server_reflection_client::ServerReflectionClient, server_reflection_request::MessageRequest,
        server_reflection_response::MessageResponse, ServerReflectionRequest,
    };
    let mut refl = ServerReflectionClient::new(ch);
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut resp = refl.server_reflection_info(tokio_stream::iter(vec![req])).await.unwrap().into_inner();
    let m = resp.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(l)) = m.message_response else { panic!("{m:?}") };
    let names: Vec<String> = l.service.into_iter().map(|s| s.name).collect();
    assert!(
        names.contains(&"calor.v1.CalorService".to_string()) && names.contains(&"grpc.health.v1.Health".to_string()),
        "{names:?}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn sigterm_reports_not_serving_finishes_running_steps_and_exits() {
    let d = dir();
    let mut daemon = Daemon::start(d.path(), &["--drain", "1.5"]);
    let mut c = daemon.client().await;
    let (id, n) = slab(&mut c, &slab_scene(0.2, 0.1, 0.1, 0.005)).await;
    let mut c2 = c.clone();
    let id2 = id.clone();
    let running = tokio::spawn(async move { c2.step(step(&id2, 5e3, false, vec![5e4; n])).await });
    tokio::time::sleep(Duration::from_millis(300)).await;
    daemon.term();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let ch = tonic::transport::Channel::from_shared(daemon.url()).unwrap().connect().await.unwrap();
    let s = tonic_health::pb::health_client::HealthClient::new(ch)
        .check(tonic_health::pb::HealthCheckRequest { service: "calor.v1.CalorService".into() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(s.status, tonic_health::pb::health_check_response::ServingStatus::NotServing as i32);
    let e = c
        .create_domain(proto::CreateDomainRequest {
            scene_toml: slab_scene(0.05, 0.02, 0.02, 0.005),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::Unavailable, "{e:?}");
    let r = running.await.unwrap().expect("the running step finishes").into_inner();
    assert_eq!(r.time, 5e3);
    let status = daemon.wait(Duration::from_secs(60));
    assert!(status.success(), "{status:?}");
}

fn start(name: &str, scene: &str) -> proto::StartBatchRunRequest {
    proto::StartBatchRunRequest { scene_toml: scene.into(), name: name.into(), ..Default::default() }
}

async fn get_run(c: &mut Client, name: &str) -> proto::BatchRun {
    c.get_batch_run(proto::GetBatchRunRequest { name: name.into() }).await.unwrap().into_inner().run.unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn batch_runs_are_long_running_operations() {
    use proto::BatchRunState as S;
    let d = dir();
    let mut daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let scene =
        slab_scene(0.05, 0.02, 0.02, 0.005).replace("type = \"coupled\"", "type = \"heat_flux\"\nheat_flux = 1e4");
    // Started: answered at once, then watched to its end.
    let r = c.start_batch_run(start("small", &scene)).await.unwrap().into_inner().run.unwrap();
    assert_eq!((r.name.as_str(), r.state), ("small", S::Running as i32));
    let mut s = c.watch_batch_run(proto::WatchBatchRunRequest { name: "small".into() }).await.unwrap().into_inner();
    let mut last = None;
    while let Some(m) = s.message().await.unwrap() {
        last = m.run;
    }
    let last = last.unwrap();
    let p = last.progress.unwrap();
    assert!(last.state == S::Succeeded as i32 && p.time == 1.0 && p.energy_error < 1e-10, "{last:?}");
    let path = std::path::PathBuf::from(&last.result_path);
    assert_eq!(path, d.path().join("batch/small/result.h5"));
    let f = hdf5::File::open(&path).unwrap();
    assert_eq!(f.group("output").unwrap().len(), 2);
    assert_eq!(f.group("output/000001").unwrap().attr("time").unwrap().read_scalar::<f64>().unwrap(), 1.0);
    assert!(d.path().join("batch/small/result.xdmf").is_file());
    // It stays readable afterwards.
    assert_eq!(get_run(&mut c, "small").await, last);
    // The same name again would overwrite a result: refused; so is a name outside the folder.
    let e = c.start_batch_run(start("small", &scene)).await.unwrap_err();
    assert!(e.code() == Code::FailedPrecondition && e.message().contains("already has a result"), "{e:?}");
    let e = c.start_batch_run(start("../x", &scene)).await.unwrap_err();
    assert!(e.code() == Code::InvalidArgument && e.message().contains("name"), "{e:?}");
    let e = c.get_batch_run(proto::GetBatchRunRequest { name: "nope".into() }).await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound);
    assert_eq!(e.get_error_details().resource_info().unwrap().resource_type, "batch run");

    // A long run outlives the connection that started it, and stops when cancelled.
    let long = slab_scene(0.2, 0.1, 0.1, 0.005)
        .replace("end_time = 1.0", "end_time = 1e5")
        .replace("output_times = [0.5, 1.0]", "output_times = [1e5]");
    {
        let mut other = daemon.client().await;
        other.start_batch_run(start("long", &long)).await.unwrap();
    }
    let mut advanced = false;
    for _ in 0..300 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let r = get_run(&mut c, "long").await;
        assert_eq!(r.state, S::Running as i32, "{r:?}");
        if r.progress.unwrap().time > 0.0 {
            advanced = true;
            break;
        }
    }
    assert!(advanced, "the run made no progress after its client left");
    let e = c.start_batch_run(start("long", &long)).await.unwrap_err();
    assert!(e.code() == Code::FailedPrecondition && e.message().contains("is running"), "{e:?}");
    c.cancel_batch_run(proto::CancelBatchRunRequest { name: "long".into() }).await.unwrap();
    let mut s = c.watch_batch_run(proto::WatchBatchRunRequest { name: "long".into() }).await.unwrap().into_inner();
    let mut last = None;
    while let Some(m) = tokio::time::timeout(Duration::from_secs(30), s.message()).await.unwrap().unwrap() {
        last = m.run;
    }
    let last = last.unwrap();
    assert_eq!(last.state, S::Cancelled as i32, "{last:?}");
    assert_eq!(last.error_code, Code::Cancelled as u32);
    assert!(last.progress.unwrap().time < 1e5);

    // Listed by name, a page at a time.
    let page = |token: &str| proto::ListBatchRunsRequest { page_size: 1, page_token: token.into() };
    let p1 = c.list_batch_runs(page("")).await.unwrap().into_inner();
    assert_eq!(p1.runs.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), vec!["long"]);
    assert!(!p1.next_page_token.is_empty());
    let p2 = c.list_batch_runs(page(&p1.next_page_token)).await.unwrap().into_inner();
    assert_eq!(p2.runs.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), vec!["small"]);
    assert!(p2.next_page_token.is_empty());
    let e = c.list_batch_runs(proto::ListBatchRunsRequest { page_size: -1, ..Default::default() }).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);

    // A later daemon answers a finished run from its result file.
    daemon.term();
    assert!(daemon.wait(Duration::from_secs(60)).success());
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let r = get_run(&mut c, "small").await;
    assert_eq!((r.state, r.result_path.as_str()), (S::Succeeded as i32, last_path(&d, "small").as_str()));
}

fn last_path(d: &tempfile::TempDir, name: &str) -> String {
    d.path().join("batch").join(name).join("result.h5").display().to_string()
}

/// A structured grid of `nx × ny` faces on the slab's x+ face (x = lx).
fn grid_faces(lx: f64, ly: f64, lz: f64, ny: usize, nz: usize) -> (Vec<f64>, Vec<f64>) {
    let (dy, dz) = (ly / ny as f64, lz / nz as f64);
    let mut c = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            c.extend([lx, (j as f64 + 0.5) * dy, (k as f64 + 0.5) * dz]);
        }
    }
    (c, vec![dy * dz; ny * nz])
}

/// Creates a domain from `scene`; answers its id.
async fn create(c: &mut Client, scene: &str) -> String {
    let r = c.create_domain(proto::CreateDomainRequest { scene_toml: scene.into(), ..Default::default() }).await;
    r.unwrap().into_inner().domain.unwrap().domain_id
}

async fn grid_slab(c: &mut Client, scene: &str) -> String {
    let id = create(c, scene).await;
    let (centres, areas) = grid_faces(0.05, 0.02, 0.02, 3, 5);
    let q = c
        .register_interface(proto::RegisterInterfaceRequest {
            domain_id: id.clone(),
            boundary: "wet".into(),
            centres,
            areas,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .quality
        .unwrap();
    assert!(q.unmatched == 0 && q.area_mismatch.abs() < 1e-12, "{q:?}");
    id
}

/// Coupling step k of the restart test (flux varies by face and step).
fn restart_step(id: &str, k: usize, tentative: bool) -> proto::StepRequest {
    step(id, 3.0, tentative, restart_flux(k))
}

/// The restart tests' flux of step k, varying by face and step [W/m²].
fn restart_flux(k: usize) -> Vec<f64> {
    (0..15).map(|f| 1e4 + 500.0 * f as f64 + 1e3 * k as f64).collect()
}

/// A resumed run against the same run without a restart: the last walls
/// each answered and the whole fields, bit for bit.
async fn assert_same_run(c: &mut Client, resumed: (&str, &[f64]), straight: (&str, &[f64])) {
    let bits = |v: &[f64]| v.iter().map(|t| t.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(resumed.1), bits(straight.1));
    let (a, _) = field(c, resumed.0, proto::Field::Temperature, 0).await;
    let (b, _) = field(c, straight.0, proto::Field::Temperature, 0).await;
    assert_eq!(bits(&a), bits(&b));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_daemon_restart_with_a_state_folder_continues_a_coupled_run_bit_for_bit() {
    let d = dir();
    let state = d.path().join("state");
    let args = ["--state-dir", state.to_str().unwrap()];
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let mut first = Daemon::start(d.path(), &args);
    let mut c = first.client().await;
    let id = grid_slab(&mut c, &scene).await;
    for k in 0..3 {
        c.step(restart_step(&id, k, true)).await.unwrap();
        c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap();
    }
    // A tentative step is pending when the daemon is stopped: it is rolled back.
    c.step(restart_step(&id, 99, true)).await.unwrap();
    first.term();
    assert!(first.wait(Duration::from_secs(60)).success());
    assert!(state.join(format!("{id}.h5")).is_file());

    let second = Daemon::start(d.path(), &args);
    let mut c = second.client().await;
    let list = c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner().domains;
    assert_eq!(list.len(), 1);
    assert!(list[0].domain_id == id && list[0].time == 9.0 && !list[0].pending, "{:?}", list[0]);
    assert_eq!(list[0].interfaces, vec!["wet".to_string()]);
    let mut resumed = Vec::new();
    for k in 3..6 {
        resumed = c.step(restart_step(&id, k, false)).await.unwrap().into_inner().temperatures[0].t_wall.clone();
    }
    // The same run without a restart, on the same daemon.
    let fresh = grid_slab(&mut c, &scene).await;
    let mut straight = Vec::new();
    for k in 0..6 {
        straight = c.step(restart_step(&fresh, k, false)).await.unwrap().into_inner().temperatures[0].t_wall.clone();
    }
    assert_same_run(&mut c, (&id, &resumed), (&fresh, &straight)).await;
    // A deleted domain's state file goes with it.
    c.delete_domain(proto::DeleteDomainRequest { domain_id: id.clone() }).await.unwrap();
    assert!(!state.join(format!("{id}.h5")).exists());
    // The verbs: snapshot to a named file, restore as a new domain.
    let snap = c
        .snapshot_domain(proto::SnapshotDomainRequest { domain_id: fresh.clone(), name: "keep.h5".into() })
        .await
        .unwrap()
        .into_inner();
    assert!(snap.time == 18.0 && snap.bytes > 0, "{snap:?}");
    let r = c
        .restore_domain(proto::RestoreDomainRequest { name: "keep.h5".into(), ..Default::default() })
        .await
        .unwrap()
        .into_inner();
    let info = r.domain.unwrap();
    assert!(info.time == 18.0 && info.domain_id != fresh && info.interfaces == vec!["wet".to_string()]);
    let e = c
        .restore_domain(proto::RestoreDomainRequest { name: "nope.h5".into(), ..Default::default() })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound);
    let e = c
        .restore_domain(proto::RestoreDomainRequest { name: "../x.h5".into(), ..Default::default() })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
}

/// Sub-cycled step k: 0.5 s of flux (varying by face and step) into a
/// window of 2 s.
fn window_step(id: &str, k: usize) -> proto::StepRequest {
    proto::StepRequest { solid_dt: Some(2.0), request_id: format!("w{k}"), ..step(id, 0.5, false, restart_flux(k)) }
}

/// A sub-cycled run stopped with its window part full and restarted from
/// its state folder continues bit for bit, the window's heat kept exactly
/// once: the daemon saved it with the solid.
#[tokio::test(flavor = "multi_thread")]
async fn a_sub_cycled_window_survives_a_daemon_restart_bit_for_bit() {
    let d = dir();
    let state = d.path().join("state");
    let args = ["--state-dir", state.to_str().unwrap()];
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let mut first = Daemon::start(d.path(), &args);
    let mut c = first.client().await;
    let id = grid_slab(&mut c, &scene).await;
    let mut pending = 0.0;
    for k in 0..7 {
        let r = c.step(window_step(&id, k)).await.unwrap().into_inner();
        let e = r.energy.unwrap();
        // Steps 0-3 fill the first window (closed by step 3); 4-6 the second.
        assert_eq!(e.window_heat == 0.0, k == 3, "step {k}: {e:?}");
        assert_eq!(r.time, 0.5 * (k + 1) as f64);
        pending = e.window_heat;
    }
    first.term();
    assert!(first.wait(Duration::from_secs(60)).success());

    let second = Daemon::start(d.path(), &args);
    let mut c = second.client().await;
    let mut resumed = Vec::new();
    for k in 7..12 {
        let r = c.step(window_step(&id, k)).await.unwrap().into_inner();
        if k == 7 {
            // The window came back: step 7 closes it with steps 4-6's heat.
            assert!(pending > 0.0 && r.energy.as_ref().unwrap().window_heat == 0.0, "{r:?}");
            let e = r.energy.as_ref().unwrap();
            assert!((e.heat_in - (pending + e.interface_heat)).abs() <= 1e-12 * e.heat_in, "{e:?}");
        }
        resumed = r.temperatures[0].t_wall.clone();
    }
    let fresh = grid_slab(&mut c, &scene).await;
    let mut straight = Vec::new();
    for k in 0..12 {
        straight = c.step(window_step(&fresh, k)).await.unwrap().into_inner().temperatures[0].t_wall.clone();
    }
    assert_same_run(&mut c, (&id, &resumed), (&fresh, &straight)).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn tls_serves_with_the_given_certificate() {
    let d = dir();
    let (cert, key) = (d.path().join("cert.pem"), d.path().join("key.pem"));
    let ok = std::process::Command::new("openssl")
        .args(["req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=localhost"])
        .args(["-addext", "subjectAltName=DNS:localhost", "-addext", "basicConstraints=critical,CA:FALSE"])
        .arg("-keyout")
        .arg(&key)
        .arg("-out")
        .arg(&cert)
        .stderr(std::process::Stdio::null())
        .status()
        .expect("openssl (Debian package openssl) makes the test certificate");
    assert!(ok.success());
    let daemon = Daemon::start(d.path(), &["--tls-cert", cert.to_str().unwrap(), "--tls-key", key.to_str().unwrap()]);
    let port = daemon.addr.rsplit(':').next().unwrap().to_string();
    let tls = tonic::transport::ClientTlsConfig::new()
        .ca_certificate(tonic::transport::Certificate::from_pem(std::fs::read(&cert).unwrap()))
        .domain_name("localhost");
    let ch = tonic::transport::Channel::from_shared(format!("https://localhost:{port}"))
        .unwrap()
        .tls_config(tls)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut c = proto::calor_service_client::CalorServiceClient::new(ch);
    assert!(c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner().domains.is_empty());
    // Plain text to a TLS port does not get through.
    let mut plain =
        proto::calor_service_client::CalorServiceClient::connect(format!("http://127.0.0.1:{port}")).await.unwrap();
    assert!(plain.list_domains(proto::ListDomainsRequest::default()).await.is_err());
}

#[test]
fn the_coupling_bench_splits_the_round_trip() {
    // `calor bench --coupling` as a user runs it, its JSON read back.
    let d = dir();
    let json = d.path().join("coupling.json");
    let backends = if common::gpu_available() { "cpu,gpu" } else { "cpu" };
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_calor"))
        .args(["bench", "--coupling", "--faces", "16,100", "--repeats", "3", "--precision", "f32,f64"])
        .args(["--backend", backends, "--json"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let n_backends = backends.split(',').count();
    assert_eq!(rows.len(), 2 * 2 * n_backends);
    for r in rows {
        let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
        let (faces, rtt, server, compute) = (f("faces"), f("round_trip"), f("server"), f("compute"));
        assert!(rtt >= server && server >= compute && compute > 0.0, "{r}");
        assert!((f("transport") - (rtt - server)).abs() < rtt, "{r}");
        assert!(f("request_bytes") > 8.0 * faces && f("response_bytes") > 8.0 * faces, "{r}");
        // A GPU domain reads back the wall rows (one value per element) and a
        // few scalars, never the state: at most 16 B per face and 4 KiB,
        // where the whole state is 3 × 16 B per particle.
        let readback = f("readback_bytes");
        if r["backend"] == "gpu" {
            assert!(readback > 0.0 && readback <= 16.0 * faces + 4096.0, "{r}");
        } else {
            assert_eq!(readback, 0.0, "{r}");
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn large_boundaries_stream_and_oversize_messages_are_refused() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &["--max-message", "65536"]);
    let mut c = daemon.client().await;
    // 3 × 100 × 100 particles: the x+ face has 10⁴ elements, 560 kB of arrays.
    let scene = slab_scene(0.003, 0.1, 0.1, 0.001);
    let r = c
        .create_domain(proto::CreateDomainRequest { scene_toml: scene, ..Default::default() })
        .await
        .unwrap()
        .into_inner();
    assert!(r.surfaces_omitted);
    let b = &r.boundaries[0];
    assert!(b.name == "wet" && b.elements == 10_000 && b.points.is_empty(), "{:?}", (&b.name, b.elements));
    let id = r.domain.unwrap().domain_id;
    let mut s = c
        .read_boundary(proto::ReadBoundaryRequest { domain_id: id.clone(), boundary: "wet".into(), chunk_elements: 0 })
        .await
        .unwrap()
        .into_inner();
    let (mut areas, mut points, mut chunks) = (Vec::new(), Vec::new(), 0);
    while let Some(ch) = s.message().await.unwrap() {
        assert_eq!(ch.offset as usize, areas.len());
        assert!(ch.points.len() == 3 * ch.areas.len() && ch.normals.len() == 3 * ch.areas.len());
        areas.extend(ch.areas);
        points.extend(ch.points);
        chunks += 1;
    }
    // 7 doubles per element in (65536 − 4096) / 8 doubles: 1097 elements per chunk.
    assert_eq!((areas.len(), chunks), (10_000, 10));
    assert!((areas.iter().sum::<f64>() - 0.01).abs() < 1e-15);
    let e = c
        .read_boundary(proto::ReadBoundaryRequest { domain_id: id.clone(), boundary: "dry".into(), chunk_elements: 0 })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound);
    // All 10⁴ faces in one registration: 320 kB, over the daemon's limit.
    let e = c
        .register_interface(proto::RegisterInterfaceRequest {
            domain_id: id.clone(),
            boundary: "wet".into(),
            centres: points,
            areas,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::OutOfRange, "{e:?}");
    assert!(e.message().contains("too large"), "{}", e.message());
    // The daemon and the domain are as they were.
    let info = &c.list_domains(proto::ListDomainsRequest::default()).await.unwrap().into_inner().domains[0];
    assert!(info.interfaces.is_empty() && info.time == 0.0);
}

#[tokio::test(flavor = "multi_thread")]
async fn memory_and_domain_limits_are_enforced() {
    let d = dir();
    // Two small domains are estimated at 1.17 MB (backend and host, their
    // surfaces included: every particle of these 160 lies on one), the large
    // one at several MB.
    let daemon = Daemon::start(d.path(), &["--max-domains", "2", "--max-memory", "2000000"]);
    let mut c = daemon.client().await;
    let small = slab_scene(0.05, 0.02, 0.02, 0.005);
    let (a, _) = slab(&mut c, &small).await;
    let e = c
        .create_domain(proto::CreateDomainRequest {
            scene_toml: slab_scene(0.1, 0.05, 0.05, 0.0025),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert!(e.code() == Code::ResourceExhausted && e.message().contains("--max-memory"), "{e:?}");
    slab(&mut c, &small).await;
    let e = c
        .create_domain(proto::CreateDomainRequest { scene_toml: small.clone(), ..Default::default() })
        .await
        .unwrap_err();
    assert!(e.code() == Code::ResourceExhausted && e.message().contains("--max-domains"), "{e:?}");
    // Deleting one frees its place.
    c.delete_domain(proto::DeleteDomainRequest { domain_id: a }).await.unwrap();
    slab(&mut c, &small).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn gpu_domains_repeat_tentative_steps_bit_for_bit_and_agree_with_the_cpu() {
    if !common::gpu_available() {
        return;
    }
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let mut walls = Vec::new();
    for backend in [proto::Backend::Cpu, proto::Backend::Gpu] {
        let r = c
            .create_domain(proto::CreateDomainRequest {
                scene_toml: scene.clone(),
                backend: backend as i32,
                precision: proto::Precision::F64 as i32,
            })
            .await
            .unwrap()
            .into_inner();
        let info = r.domain.unwrap();
        assert_eq!(info.backend, backend as i32);
        let b = &r.boundaries[0];
        c.register_interface(proto::RegisterInterfaceRequest {
            domain_id: info.domain_id.clone(),
            boundary: "wet".into(),
            centres: b.points.clone(),
            areas: b.areas.clone(),
            ..Default::default()
        })
        .await
        .unwrap();
        let n = b.areas.len();
        let id = info.domain_id;
        let a = c.step(step(&id, 20.0, true, vec![3e4; n])).await.unwrap().into_inner();
        let again = c.step(step(&id, 20.0, true, vec![3e4; n])).await.unwrap().into_inner();
        assert_eq!(wall(&a), wall(&again), "{backend:?}: a repeated tentative step is bit for bit the same");
        c.rollback(proto::RollbackRequest { domain_id: id.clone(), part: None }).await.unwrap();
        assert!(field(&mut c, &id, proto::Field::Temperature, 0).await.0.iter().all(|&t| t == 300.0));
        let r = c.step(step(&id, 20.0, false, vec![3e4; n])).await.unwrap().into_inner();
        assert_eq!(wall(&r), wall(&a));
        walls.push(r.temperatures[0].t_wall.clone());
    }
    // Conformance tolerance in f64: 1e-11 of the change (tests/conformance.rs).
    let rise = walls[0].iter().map(|t| t - 300.0).fold(0.0, f64::max);
    for (x, y) in walls[0].iter().zip(&walls[1]) {
        assert!((x - y).abs() <= 1e-11 * rise, "cpu {x} gpu {y}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_seed_cube_coupled_through_the_service_matches_calor_run() {
    // The seed cube as written, once through `runner::run` (its heat_flux
    // boundary), once through the daemon with the boundary `coupled` and a
    // client sending the same 10 kW/m² on one face per element.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/seed-cube.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let scene = calor::Scene::parse(&text, std::path::Path::new(".")).unwrap();
    let end = scene.run.as_ref().unwrap().end_time;
    let mut d = calor::Domain::new(scene, Some(calor::scene::BackendKind::Cpu), None).unwrap();
    let reference = calor::runner::run(&mut d, None, |_, _| {}).unwrap();
    let coupled = text.replace("type = \"heat_flux\"\nheat_flux = 1.0e4", "type = \"coupled\"\n#");
    assert_ne!(coupled, text);

    let dir = dir();
    let daemon = Daemon::start(dir.path(), &[]);
    let mut c = daemon.client().await;
    let r = c
        .create_domain(proto::CreateDomainRequest {
            scene_toml: coupled,
            backend: proto::Backend::Cpu as i32,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let id = r.domain.unwrap().domain_id;
    let b = &r.boundaries[0];
    let n = b.areas.len();
    c.register_interface(proto::RegisterInterfaceRequest {
        domain_id: id.clone(),
        boundary: "heated".into(),
        centres: b.points.clone(),
        areas: b.areas.clone(),
        ..Default::default()
    })
    .await
    .unwrap();
    // The output times are 2, 10, 20 and 100 hundredths of the end time: the
    // runner's own stops, so both take the same steps.
    let mut worst: f64 = 0.0;
    let mut k_out = 0;
    for k in 1..=100 {
        let s = proto::StepRequest {
            domain_id: id.clone(),
            dt: end / 100.0,
            tentative: false,
            loads: vec![proto::InterfaceLoad {
                interface: "heated".into(),
                values: Some(Values::Flux(FluxValues { q: vec![1.0e4; n] })),
            }],
            ..Default::default()
        };
        c.step(s).await.unwrap();
        if [2, 10, 20, 100].contains(&k) {
            let p = c.read_probes(proto::ReadProbesRequest { domain_id: id.clone() }).await.unwrap().into_inner();
            for (a, b) in p.probes[0].values.iter().zip(&reference.probes[k_out][0]) {
                worst = worst.max((a - b).abs());
            }
            k_out += 1;
        }
    }
    // The rise at x = 0 is about 260 K. The only differences: the coupled
    // step lands on t + dt, the runner on k·end/100 (a step of a few ulps of
    // the clock differs), and q a / a for the element flux; in f32 (ulp of
    // 300 K = 3e-5 K) measured 6.9e-5 K; the bound is 16 ulps.
    eprintln!("seed cube, service vs calor run: largest probe difference {worst:.3e} K");
    assert!(worst < 5e-4, "{worst} K");
}

#[tokio::test(flavor = "multi_thread")]
async fn domains_are_got_and_listed_in_pages_and_a_diverged_solve_carries_its_residual() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(slab(&mut c, &scene).await.0);
    }
    ids.sort();
    let got = c.get_domain(proto::GetDomainRequest { domain_id: ids[1].clone() }).await.unwrap().into_inner();
    let got = got.domain.unwrap();
    assert_eq!(got.domain_id, ids[1]);
    assert_eq!((got.backend, got.precision), (proto::Backend::Cpu as i32, proto::Precision::F64 as i32));
    let e = c.get_domain(proto::GetDomainRequest { domain_id: "dnone".into() }).await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound);
    // Pages of two: every domain once, in id order, then no token.
    let (mut seen, mut token) = (Vec::new(), String::new());
    loop {
        let p = c
            .list_domains(proto::ListDomainsRequest { page_size: 2, page_token: token.clone() })
            .await
            .unwrap()
            .into_inner();
        assert!(p.domains.len() <= 2);
        seen.extend(p.domains.into_iter().map(|d| d.domain_id));
        if p.next_page_token.is_empty() {
            break;
        }
        token = p.next_page_token;
    }
    assert_eq!(seen, ids);

    // One CG iteration to a 1e-14 tolerance cannot converge: FAILED_PRECONDITION
    // (the caller's inputs, not a daemon fault) with the residual in the
    // ErrorInfo, and the domain at its committed state.
    let implicit = scene.replace(
        "precision = \"f64\"",
        "precision = \"f64\"\nintegrator = \"implicit\"\nsolver_max_iterations = 1\nsolver_tolerance = 1e-14",
    );
    let (id, n) = slab(&mut c, &implicit).await;
    let e = c.step(step(&id, 5.0, false, vec![5e4; n])).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition, "{e:?}");
    let info = e.get_error_details().error_info().cloned().unwrap();
    assert_eq!(info.reason, "SOLVER_DIVERGED");
    let residual: f64 = info.metadata["residual"].parse().unwrap();
    assert!(residual > 1e-14 && residual.is_finite(), "{info:?}");
    assert_eq!(info.metadata["iterations"], "1");
    let after = c.get_domain(proto::GetDomainRequest { domain_id: id }).await.unwrap().into_inner().domain.unwrap();
    assert!(after.time == 0.0 && after.steps == 0 && !after.pending, "{after:?}");
}

/// `calor health` (container health checks, job scripts): SERVING from a
/// running daemon, a non-zero exit naming the address when nothing listens,
/// and NOT_SERVING while a stopping daemon drains.
#[test]
fn calor_health_reports_serving_and_fails_otherwise() {
    let health = |addr: &str, extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_calor"))
            .args(["health", "--address", addr, "--timeout", "2"])
            .args(extra)
            .output()
            .unwrap()
    };
    let d = dir();
    let mut daemon = Daemon::start(d.path(), &["--drain", "3"]);
    let ok = health(&daemon.addr, &[]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(String::from_utf8_lossy(&ok.stdout).contains("SERVING"));
    let unknown = health(&daemon.addr, &["--service", "no.such.Service"]);
    assert!(!unknown.status.success());
    daemon.term();
    std::thread::sleep(Duration::from_millis(500));
    let draining = health(&daemon.addr, &[]);
    assert!(!draining.status.success());
    assert!(String::from_utf8_lossy(&draining.stderr).contains("NOT_SERVING"), "{draining:?}");
    assert!(daemon.wait(Duration::from_secs(30)).success());
    let gone = health(&daemon.addr, &[]);
    assert!(!gone.status.success());
    assert!(String::from_utf8_lossy(&gone.stderr).contains(&daemon.addr), "{gone:?}");
}

/// Retry safety under deadlines near the step's duration: every plain step
/// carries a request id and is retried with the same id until it answers.
/// However the deadlines cut the calls (answer lost after the step was
/// applied, caller gone and the step rolled back, or no answer at all), the
/// domain ends where a serial run of the same steps ends, bit for bit: no
/// step is ever applied twice or lost. Then expected_time refuses a stale
/// step with ABORTED.
#[tokio::test(flavor = "multi_thread")]
async fn retried_steps_under_deadlines_are_applied_exactly_once() {
    const TRIES: usize = 400;
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let scene = slab_scene(0.05, 0.02, 0.02, 0.0025);
    let (id, n) = slab(&mut c, &scene).await;
    let (reference, _) = slab(&mut c, &scene).await;
    let q = |k: usize| vec![1e4 + 10.0 * k as f64; n];
    let dt = 2.0;
    // The step's duration on this machine, to place the deadlines around it.
    let t0 = std::time::Instant::now();
    for k in 0..5 {
        c.step(step(&reference, dt, false, q(k))).await.unwrap();
    }
    let step_time = t0.elapsed() / 5;
    c.delete_domain(proto::DeleteDomainRequest { domain_id: reference.clone() }).await.unwrap();
    let (mut cut, mut replayed) = (0, 0);
    for k in 0..TRIES {
        let mut req = step(&id, dt, false, q(k));
        req.request_id = format!("step-{k}");
        // Deadlines from 0.2 to 1.8 step durations, then retries without one.
        let mut deadline = Some(step_time.mul_f64(0.2 + 1.6 * (k % 17) as f64 / 16.0));
        loop {
            let mut r = Request::new(req.clone());
            if let Some(t) = deadline.take() {
                r.set_timeout(t);
            }
            match c.step(r).await {
                Ok(a) => {
                    replayed += a.into_inner().replayed as usize;
                    break;
                }
                Err(e) if matches!(e.code(), Code::DeadlineExceeded | Code::Cancelled) => cut += 1,
                Err(e) => panic!("step {k}: {e}"),
            }
        }
    }
    // The same steps, serially, on a fresh domain.
    let (serial, _) = slab(&mut c, &scene).await;
    for k in 0..TRIES {
        c.step(step(&serial, dt, false, q(k))).await.unwrap();
    }
    let get = |id: &str| proto::GetDomainRequest { domain_id: id.into() };
    let (a, b) = (
        c.get_domain(get(&id)).await.unwrap().into_inner().domain.unwrap(),
        c.get_domain(get(&serial)).await.unwrap().into_inner().domain.unwrap(),
    );
    eprintln!(
        "{TRIES} steps of {step_time:?}: {cut} cut by their deadline, {replayed} retries answered from memory; \
         t = {} s, {} integrator steps (serial: {} s, {})",
        a.time, a.steps, b.time, b.steps
    );
    assert_eq!((a.time, a.steps), (b.time, b.steps), "a step was applied twice or lost");
    let (ta, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
    let (tb, _) = field(&mut c, &serial, proto::Field::Temperature, 0).await;
    assert!(ta.iter().zip(&tb).all(|(x, y)| x.to_bits() == y.to_bits()), "the fields differ");
    // expected_time: a step from a committed state the domain is not in is refused, untouched.
    let mut stale = step(&id, dt, false, q(0));
    stale.expected_time = Some(a.time - dt);
    let e = c.step(stale).await.unwrap_err();
    assert_eq!(e.code(), Code::Aborted, "{e}");
    let info = e.get_details_error_info().expect("ErrorInfo");
    assert_eq!(info.reason, "STALE_STATE");
    let mut fresh = step(&id, dt, false, q(0));
    fresh.expected_time = Some(a.time);
    let r = c.step(fresh).await.unwrap().into_inner();
    assert_eq!(r.committed_time, a.time + dt);
}

#[tokio::test(flavor = "multi_thread")]
async fn oversized_scenes_are_refused_before_anything_is_allocated() {
    let d = dir();
    std::fs::write(d.path().join("cube.stl"), common::box_stl([0.0; 3], [1.0; 3])).unwrap();
    std::fs::write(d.path().join("tet.stl"), common::tetrahedron_stl(1.0)).unwrap();
    let state = d.path().join("state");
    let daemon = Daemon::start(d.path(), &["--state-dir", state.to_str().unwrap()]);
    let mut c = daemon.client().await;
    // A small domain first, snapshotted for the restore case below.
    let (id, _) = slab(&mut c, &slab_scene(0.05, 0.02, 0.02, 0.005)).await;
    c.snapshot_domain(proto::SnapshotDomainRequest { domain_id: id, name: "small.h5".into() }).await.unwrap();
    let before = status_bytes(daemon.child.id(), "VmHWM");
    let cube = |dx: f64, shape: &str| {
        format!(
            "{}{}[[body]]\nname = \"cube\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {shape}\n[run]\nend_time = 1.0\n",
            common::numerics(dx, ""),
            common::material("steel", 7850.0, 460.0, 45.0)
        )
    };
    let boxed = "{ type = \"box\", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0] }";
    let stl = "{ type = \"stl\", path = \"cube.stl\" }";
    let tet = "{ type = \"stl\", path = \"tet.stl\" }";
    // (scene, expected code, what the message names). 1/292 gives 2.5·10⁷
    // particles, above the default --max-particles of 2·10⁷, and so does the
    // tetrahedron at 1/500 (about 2.08·10⁷, its volume / dx³, counted row
    // by row as every body is); 1/380 gives 5.5·10⁷, above the scene limit
    // of 5·10⁷.
    let cases = [
        (cube(1.0 / 292.0, boxed), Code::ResourceExhausted, "--max-particles"),
        (cube(1.0 / 500.0, tet), Code::ResourceExhausted, "--max-particles"),
        (cube(1.0 / 380.0, stl), Code::InvalidArgument, "[numerics] `spacing`"),
        (cube(1e-4, boxed), Code::InvalidArgument, "[numerics] `spacing`"),
    ];
    for (k, (scene, code, names)) in cases.iter().enumerate() {
        let t = std::time::Instant::now();
        let e = c
            .create_domain(proto::CreateDomainRequest { scene_toml: scene.clone(), ..Default::default() })
            .await
            .unwrap_err();
        let took = t.elapsed();
        println!("oversized case {k}: {:?} in {took:?}", e.code());
        assert!(e.code() == *code && e.message().contains(names), "case {k}: {e:?}");
        // The bound of the refusal's cost: the lattice count is O(rows), a
        // few milliseconds here; 100 ms leaves room for a loaded machine.
        assert!(took < Duration::from_millis(100), "case {k}: refused after {took:?}");
        let t = std::time::Instant::now();
        let e = c.start_batch_run(start(&format!("big{k}"), scene)).await.unwrap_err();
        assert!(e.code() == *code && e.message().contains(names), "batch case {k}: {e:?}");
        assert!(t.elapsed() < Duration::from_millis(100), "batch case {k}: refused after {:?}", t.elapsed());
    }
    // Nothing large was allocated: the peak grew by less than 64 MB
    // (the 1/292 lattice alone would take 2 GB).
    let grown = status_bytes(daemon.child.id(), "VmHWM") - before;
    println!("oversized: peak RSS {before} -> {} bytes", before + grown);
    assert!(grown < 64 << 20, "peak RSS grew by {grown} bytes");
    drop(c);
    drop(daemon);
    // A snapshot restored under a lower particle limit is refused before the build.
    let daemon = Daemon::start(d.path(), &["--state-dir", state.to_str().unwrap(), "--max-particles", "100"]);
    let mut c = daemon.client().await;
    let e = c
        .restore_domain(proto::RestoreDomainRequest { name: "small.h5".into(), ..Default::default() })
        .await
        .unwrap_err();
    assert!(e.code() == Code::ResourceExhausted && e.message().contains("--max-particles"), "{e:?}");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_cancelled_long_step_frees_its_domain_within_100_ms_at_its_committed_state() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let mut other = daemon.client().await;
    for integrator in ["explicit", "implicit"] {
        let scene = slab_scene(0.1, 0.05, 0.05, 0.0025).replace(
            "precision = \"f64\"",
            &format!("precision = \"f64\"\nintegrator = \"{integrator}\"\ntime_step = 0.05"),
        );
        let (id, n) = slab(&mut c, &scene).await;
        // The cost of one integrator step here, from a short plain step.
        let t = std::time::Instant::now();
        let r = c.step(step(&id, 2.0, false, vec![1e4; n])).await.unwrap().into_inner();
        let per_step = t.elapsed().as_secs_f64() / r.substeps.max(1) as f64;
        let (before, _) = field(&mut c, &id, proto::Field::Temperature, 0).await;
        // A step that would take 15 s (and so at least 10 s on a faster machine).
        let dt = 0.05 * (15.0 / per_step).ceil();
        for drop_it in [false, true] {
            let long = step(&id, dt, false, vec![1e4; n]);
            let started = std::time::Instant::now();
            if drop_it {
                // The client gives up: the call's future is dropped (the stream reset).
                let r = tokio::time::timeout(Duration::from_millis(300), c.step(long)).await;
                assert!(r.is_err(), "{integrator}: the step answered within 0.3 s");
            } else {
                let mut req = Request::new(long);
                req.set_timeout(Duration::from_millis(300));
                // The client's timer or the daemon's (grpc-timeout) ends it first.
                let e = c.step(req).await.unwrap_err();
                assert!(matches!(e.code(), Code::DeadlineExceeded | Code::Cancelled), "{integrator}: {e:?}");
            }
            let cancelled = std::time::Instant::now();
            // The domain's lock is free again: a read that needs it answers.
            let (after, _) = field(&mut other, &id, proto::Field::Temperature, 0).await;
            let freed = cancelled.elapsed();
            // 100 ms is the bound asked of cancellation; one integrator step
            // here is a few milliseconds, the read of 3 200 values less.
            assert!(freed < Duration::from_millis(100), "{integrator} (dropped: {drop_it}): freed after {freed:?}");
            assert!(started.elapsed() < Duration::from_secs(2));
            // At the committed state, bit for bit.
            assert!(before.iter().zip(&after).all(|(a, b)| a.to_bits() == b.to_bits()), "{integrator}: state changed");
            let info = c.get_domain(proto::GetDomainRequest { domain_id: id.clone() }).await.unwrap().into_inner();
            assert_eq!(info.domain.unwrap().time, 2.0, "{integrator}");
        }
        // The domain goes on stepping from there.
        c.step(step(&id, 0.1, false, vec![1e4; n])).await.unwrap();
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn wall_temperatures_are_read_without_a_step_and_keep_loads_change_nothing() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let mut c = daemon.client().await;
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let (id, n) = slab(&mut c, &scene).await;
    let read = |names: Vec<&str>| proto::ReadWallTemperaturesRequest {
        domain_id: id.clone(),
        interfaces: names.into_iter().map(str::to_string).collect(),
        part: None,
        response_dt: None,
    };
    // Before any step: the initial state, uniform 300 K, at t = 0.
    let r0 = c.read_wall_temperatures(read(vec![])).await.unwrap().into_inner();
    assert_eq!((r0.time, r0.committed_time, r0.pending), (0.0, 0.0, false));
    assert_eq!(r0.temperatures.len(), 1);
    assert_eq!(r0.temperatures[0].interface, "wet");
    let w0 = &r0.temperatures[0].t_wall;
    // The wall read-out sums weights against θ = T − T_ref: round-off of 300 K only.
    assert!(w0.len() == n && w0.iter().all(|&t| (t - 300.0).abs() < 1e-9), "{w0:?}");
    // After a plain step: what the step answered, bit for bit, nothing advanced.
    let a = c.step(step(&id, 2.0, false, vec![2e4; n])).await.unwrap().into_inner();
    for _ in 0..2 {
        let r = c.read_wall_temperatures(read(vec!["wet"])).await.unwrap().into_inner();
        assert_eq!(r.temperatures[0].t_wall, a.temperatures[0].t_wall);
        assert_eq!((r.time, r.committed_time, r.pending), (2.0, 2.0, false));
    }
    let info = c.get_domain(proto::GetDomainRequest { domain_id: id.clone() }).await.unwrap().into_inner();
    let info = info.domain.unwrap();
    assert_eq!((info.time, info.steps), (2.0, a.substeps), "reading advanced the domain");
    // While a tentative step is pending: its state; after the rollback: the committed one.
    let b = c.step(step(&id, 1.0, true, vec![5e4; n])).await.unwrap().into_inner();
    let r = c.read_wall_temperatures(read(vec![])).await.unwrap().into_inner();
    assert_eq!(r.temperatures[0].t_wall, b.temperatures[0].t_wall);
    assert_eq!((r.time, r.committed_time, r.pending), (3.0, 2.0, true));
    c.rollback(proto::RollbackRequest { domain_id: id.clone(), part: None }).await.unwrap();
    let r = c.read_wall_temperatures(read(vec![])).await.unwrap().into_inner();
    assert_eq!(r.temperatures[0].t_wall, a.temperatures[0].t_wall);
    // Refusals: an unknown interface or domain, an interface asked twice.
    let err = c.read_wall_temperatures(read(vec!["dry"])).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound, "{err:?}");
    assert!(err.message().contains("dry"), "{err:?}");
    let err = c.read_wall_temperatures(read(vec!["wet", "wet"])).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{err:?}");
    assert!(err.message().contains("interfaces[1]"), "{err:?}");
    let err = c
        .read_wall_temperatures(proto::ReadWallTemperaturesRequest {
            domain_id: "nope".into(),
            interfaces: vec![],
            part: None,
            response_dt: None,
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::NotFound, "{err:?}");

    // KEEP: the same step as leaving the interface out, bit for bit, on a
    // twin domain; a KEEP for an unknown interface is refused.
    let (twin, _) = slab(&mut c, &scene).await;
    c.step(step(&twin, 2.0, false, vec![2e4; n])).await.unwrap();
    let keep = proto::InterfaceLoad { interface: "wet".into(), values: Some(Values::Keep(proto::KeepValues {})) };
    let plain = |domain_id: &str, loads: Vec<proto::InterfaceLoad>| proto::StepRequest {
        domain_id: domain_id.into(),
        dt: 1.0,
        loads,
        ..Default::default()
    };
    let kept = c.step(plain(&id, vec![keep.clone()])).await.unwrap().into_inner();
    let left_out = c.step(plain(&twin, vec![])).await.unwrap().into_inner();
    assert_eq!(kept.temperatures[0].t_wall, left_out.temperatures[0].t_wall);
    assert!(kept.temperatures[0].t_wall.iter().zip(&a.temperatures[0].t_wall).all(|(k, a)| k > a));
    let err =
        c.step(plain(&id, vec![proto::InterfaceLoad { interface: "dry".into(), ..keep.clone() }])).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound, "{err:?}");
    let err = c.step(plain(&id, vec![keep.clone(), keep])).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{err:?}");
    assert!(err.message().contains("loads[1].interface"), "{err:?}");
}

/// The parts of a participant: part k's faces, by their index among all faces.
fn split(faces: usize, parts: usize, shuffle: bool) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..faces).collect();
    if shuffle {
        // A fixed permutation (a decomposition numbers faces its own way).
        order.sort_by_key(|&f| (f * 7919) % faces);
    }
    // The last part holds no face when there are several (a rank without the patch).
    let holding = if parts > 2 { parts - 1 } else { parts };
    let mut out = vec![Vec::new(); parts];
    for (i, f) in order.into_iter().enumerate() {
        out[i * holding / faces].push(f);
    }
    out
}

fn part(index: usize, count: usize) -> Option<proto::Part> {
    Some(proto::Part { index: index as u32, count: count as u32 })
}

/// Registers the grid faces of the slab's `wet` face in `parts` (each part
/// on its own connection, in reverse order) and answers each part's quality.
async fn register_parts(
    daemon: &Daemon,
    id: &str,
    centres: &[f64],
    areas: &[f64],
    parts: &[Vec<usize>],
    acceleration: Option<proto::Acceleration>,
    exchange: Option<proto::Exchange>,
) -> Vec<proto::InterfaceQuality> {
    let mut calls = Vec::new();
    for (k, faces) in parts.iter().enumerate().rev() {
        let mut c = daemon.client().await;
        let req = proto::RegisterInterfaceRequest {
            domain_id: id.into(),
            boundary: "wet".into(),
            centres: faces.iter().flat_map(|&f| centres[3 * f..3 * f + 3].to_vec()).collect(),
            areas: faces.iter().map(|&f| areas[f]).collect(),
            part: part(k, parts.len()),
            acceleration,
            exchange,
            ..Default::default()
        };
        calls.push(tokio::spawn(
            async move { c.register_interface(req).await.map(|r| r.into_inner().quality.unwrap()) },
        ));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let mut out = Vec::new();
    for c in calls {
        out.push(c.await.unwrap().unwrap());
    }
    out.reverse();
    out
}

/// One collective step: part k sends `q` at its faces; answers the wall
/// temperatures of every face, gathered back into the global order, the
/// solid's conductances the same way when `response` asks for them (else
/// NaN), and part 0's answer.
#[allow(clippy::too_many_arguments)]
async fn step_parts(
    clients: &mut [Client],
    id: &str,
    parts: &[Vec<usize>],
    q: &[f64],
    dt: f64,
    tentative: bool,
    request_id: &str,
    response: bool,
) -> (Vec<f64>, Vec<f64>, proto::StepResponse) {
    let mut calls = Vec::new();
    for (k, faces) in parts.iter().enumerate() {
        let mut c = clients[k].clone();
        let mut req = step(id, dt, tentative, faces.iter().map(|&f| q[f]).collect());
        req.part = part(k, parts.len());
        req.request_id = request_id.into();
        req.response = response;
        calls.push(tokio::spawn(async move { c.step(req).await.map(|r| r.into_inner()) }));
    }
    let mut t = vec![f64::NAN; q.len()];
    let mut h = vec![f64::NAN; q.len()];
    let mut first = None;
    for (k, call) in calls.into_iter().enumerate() {
        let r = call.await.unwrap().unwrap();
        let (tw, hs) = (&r.temperatures[0].t_wall, &r.temperatures[0].h_solid);
        assert_eq!(tw.len(), parts[k].len(), "part {k} is answered its own faces");
        assert_eq!(hs.len(), if response { tw.len() } else { 0 }, "part {k}'s conductances");
        for (i, &f) in parts[k].iter().enumerate() {
            t[f] = tw[i];
            if response {
                h[f] = hs[i];
            }
        }
        first.get_or_insert(r);
    }
    (t, h, first.unwrap())
}

/// A participant of 1, 2 or 4 parts (ranks), each registering and stepping
/// only its own faces over its own connection, in any order and with one
/// part holding no face, gets the temperatures of the unpartitioned
/// interface bit for bit; collective tentative steps and commits too.
#[tokio::test(flavor = "multi_thread")]
async fn partitioned_interfaces_give_the_whole_interfaces_temperatures_bit_for_bit() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &[]);
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    // Faces finer than the elements (several per quadrature sample), so
    // that the order of the map's sums shows in the last bits.
    let (centres, areas) = grid_faces(0.05, 0.02, 0.02, 13, 17);
    let n = areas.len();
    let q = |k: usize| -> Vec<f64> { (0..n).map(|f| 2e4 + 917.3 * (f as f64 * 0.71).sin() - 3e3 * k as f64).collect() };
    let mut reference: Option<Vec<Vec<u64>>> = None;
    for (parts, shuffle) in [(1, false), (2, true), (4, true), (4, false)] {
        let split = split(n, parts, shuffle);
        let mut c = daemon.client().await;
        let id = create(&mut c, &scene).await;
        let qualities = register_parts(&daemon, &id, &centres, &areas, &split, None, None).await;
        for (k, qa) in qualities.iter().enumerate() {
            // The quality covers the whole interface; the part's own counts beside it.
            assert_eq!((qa.faces, qa.parts, qa.part_faces), (n as u64, parts as u32, split[k].len() as u64), "{qa:?}");
            assert!(qa.area_mismatch.abs() < 1e-12 && qa.unmatched == 0, "{qa:?}");
        }
        let mut clients = Vec::new();
        for _ in 0..parts {
            clients.push(daemon.client().await);
        }
        let mut walls = Vec::new();
        for k in 0..3 {
            let (t, _, r) = step_parts(&mut clients, &id, &split, &q(k), 2.0, false, &format!("s{k}"), false).await;
            assert!(!r.replayed && r.time == 2.0 * (k + 1) as f64, "{r:?}");
            walls.push(t.iter().map(|t| t.to_bits()).collect::<Vec<_>>());
        }
        // Two tentative iterations of one step, the first with the solid's
        // response (each part answered its own faces' conductances, the same
        // for every split), then a collective commit.
        let (t1, h, _) = step_parts(&mut clients, &id, &split, &q(7), 2.0, true, "", true).await;
        assert!(h.iter().all(|h| h.is_finite() && *h > 0.0), "{h:?}");
        let (t2, _, r) = step_parts(&mut clients, &id, &split, &q(8), 2.0, true, "", false).await;
        assert!(r.tentative && r.committed_time == 6.0 && t1 != t2, "{r:?}");
        walls.push(h.iter().map(|h| h.to_bits()).collect());
        let mut commits = Vec::new();
        for (k, c) in clients.iter().enumerate() {
            let mut c = c.clone();
            let req = proto::CommitRequest { domain_id: id.clone(), part: part(k, parts) };
            commits.push(tokio::spawn(async move { c.commit(req).await.map(|r| r.into_inner().domain.unwrap()) }));
        }
        for call in commits {
            let dom = call.await.unwrap().unwrap();
            assert!(!dom.pending && dom.committed_time == 8.0, "{dom:?}");
        }
        walls.push(t2.iter().map(|t| t.to_bits()).collect());
        match &reference {
            None => reference = Some(walls),
            Some(r) => assert_eq!(r, &walls, "{parts} parts (shuffled: {shuffle}) differ from the whole interface"),
        }
        // A part's retry of an applied step is answered again, applied once.
        if parts > 1 {
            let k = 1;
            let mut req = step(&id, 2.0, false, split[k].iter().map(|&f| q(2)[f]).collect());
            req.part = part(k, parts);
            req.request_id = "s2".into();
            let again = clients[k].step(req.clone()).await.unwrap().into_inner();
            assert!(again.replayed, "{again:?}");
            let bits: Vec<u64> = split[k].iter().map(|&f| reference.as_ref().unwrap()[2][f]).collect();
            assert_eq!(again.temperatures[0].t_wall.iter().map(|t| t.to_bits()).collect::<Vec<_>>(), bits);
            req.loads = flux(vec![1.0; split[k].len()]);
            let e = clients[k].step(req).await.unwrap_err();
            assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
            let dom = c.get_domain(proto::GetDomainRequest { domain_id: id.clone() }).await.unwrap().into_inner();
            assert_eq!(dom.domain.unwrap().time, 8.0, "nothing applied by the retries");
        }
    }
}

/// An accelerated interface, iterated by a flow code over 1, 2 or 4 parts,
/// gets the same iterates, residuals and iteration counts bit for bit, with
/// and without the daemon's exchange; both survive a snapshot and a
/// restore; bad settings are refused naming the field.
#[tokio::test(flavor = "multi_thread")]
async fn accelerated_interfaces_iterate_alike_over_any_parts_and_survive_a_restore() {
    let d = dir();
    let state = d.path().join("state");
    let daemon = Daemon::start(d.path(), &["--state-dir", state.to_str().unwrap()]);
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let (centres, areas) = grid_faces(0.05, 0.02, 0.02, 4, 4);
    let n = areas.len();
    let acceleration = proto::Acceleration {
        method: proto::acceleration::Method::IqnIls as i32,
        relaxation: 0.2,
        max_residual: 1e-6,
        ..Default::default()
    };
    // A flow code ten times stiffer than the wall at this step: the plain
    // exchange would diverge.
    let (h_f, t_gas, dt) = (5e4, 600.0, 2.0);
    let mut reference: Option<Vec<u64>> = None;
    let mut first_id = String::new();
    let exchange = proto::Exchange { fluid_h: Some(1e5) };
    let mut counts = Vec::new();
    for (parts, shuffle, exchange) in [
        (1, false, None),
        (2, true, None),
        (4, true, None),
        (1, false, Some(exchange)),
        (2, true, Some(exchange)),
        (4, true, Some(exchange)),
    ] {
        if parts == 1 {
            reference = None;
        }
        let split = split(n, parts, shuffle);
        let mut c = daemon.client().await;
        let id = create(&mut c, &scene).await;
        register_parts(&daemon, &id, &centres, &areas, &split, Some(acceleration), exchange).await;
        let mut clients = Vec::new();
        for _ in 0..parts {
            clients.push(daemon.client().await);
        }
        let mut x = vec![300.0; n];
        let mut record = Vec::new();
        for step in 0..2 {
            for k in 1..=20 {
                let q: Vec<f64> = x.iter().map(|t| h_f * (t_gas - t)).collect();
                let (t, _, r) =
                    step_parts(&mut clients, &id, &split, &q, dt, true, &format!("{step}-{k}"), false).await;
                let it = &r.temperatures[0];
                assert_eq!(it.iteration, k, "{it:?}");
                // The part's own faces' coefficients (the walls recorded
                // below are the whole interface's, which the coefficients shape).
                assert_eq!(it.exchange_h.len(), if exchange.is_some() { it.t_wall.len() } else { 0 }, "{it:?}");
                record.extend([it.residual.to_bits(), it.relative_residual.to_bits()]);
                record.extend(t.iter().map(|t| t.to_bits()));
                x = t;
                if r.converged {
                    assert!(it.converged && it.residual <= 1e-6, "{it:?}");
                    if parts == 1 {
                        counts.push(k);
                    }
                    break;
                }
                assert!(k < 20, "no convergence in 20 iterations: {it:?}");
            }
            let mut commits = Vec::new();
            for (k, c) in clients.iter().enumerate() {
                let mut c = c.clone();
                let req = proto::CommitRequest { domain_id: id.clone(), part: part(k, parts) };
                commits.push(tokio::spawn(async move { c.commit(req).await }));
            }
            for call in commits {
                call.await.unwrap().unwrap();
            }
        }
        match &reference {
            None => reference = Some(record),
            Some(r) => assert_eq!(r, &record, "{parts} parts (shuffled: {shuffle}) iterate otherwise"),
        }
        if parts == 1 && exchange.is_some() {
            first_id = id;
        }
    }
    // IQN-ILS alone, then with the exchange (one run of each).
    eprintln!("iterations per step: {counts:?}");
    // Snapshot and restore: the interface is accelerated and exchanged
    // still (its first iteration reports a residual against the restored
    // walls, and the registered fluid_h as its coefficient).
    let mut c = daemon.client().await;
    c.snapshot_domain(proto::SnapshotDomainRequest { domain_id: first_id, name: "acc.h5".into() }).await.unwrap();
    let r = c.restore_domain(proto::RestoreDomainRequest { name: "acc.h5".into(), ..Default::default() }).await;
    let id = r.unwrap().into_inner().domain.unwrap().domain_id;
    let r = c.step(step(&id, dt, true, vec![2e4; n])).await.unwrap().into_inner();
    assert!(r.temperatures[0].iteration == 1 && r.temperatures[0].residual > 0.0, "{r:?}");
    assert!(r.temperatures[0].exchange_h.iter().all(|&a| a == 1e5), "{r:?}");
    let one = proto::RegisterInterfaceRequest {
        domain_id: id.clone(),
        boundary: "wet".into(),
        centres: centres.clone(),
        areas: areas.clone(),
        ..Default::default()
    };
    // Bad settings name their field.
    for (bad, field) in [
        (proto::Acceleration { relaxation: 1.5, ..acceleration }, "acceleration.relaxation"),
        (proto::Acceleration { max_residual: 0.0, ..acceleration }, "acceleration.max_residual"),
        (proto::Acceleration { method: 0, ..acceleration }, "acceleration.method"),
        (proto::Acceleration { filter: 2.0, ..acceleration }, "acceleration.filter"),
    ] {
        let e = c
            .register_interface(proto::RegisterInterfaceRequest { acceleration: Some(bad), ..one.clone() })
            .await
            .unwrap_err();
        assert!(e.code() == Code::InvalidArgument && e.message().contains(field), "{e:?}");
    }
    let bad = proto::RegisterInterfaceRequest { exchange: Some(proto::Exchange { fluid_h: Some(-1.0) }), ..one };
    let e = c.register_interface(bad).await.unwrap_err();
    assert!(e.code() == Code::InvalidArgument && e.message().contains("exchange.fluid_h"), "{e:?}");
}

/// A part that never arrives fails the step for the parts that did, ABORTED
/// with the missing part named and nothing applied; so does a part whose
/// call ends while it waits (a killed rank), at once; a part that leaves
/// while the step runs stops it, and the step is undone.
#[tokio::test(flavor = "multi_thread")]
async fn a_missing_or_killed_part_fails_the_collective_step_with_nothing_applied() {
    let d = dir();
    let daemon = Daemon::start(d.path(), &["--part-wait", "0.5"]);
    let mut c = daemon.client().await;
    let scene = slab_scene(0.05, 0.02, 0.02, 0.005);
    let id = create(&mut c, &scene).await;
    let (centres, areas) = grid_faces(0.05, 0.02, 0.02, 3, 5);
    let split = split(areas.len(), 3, false);
    register_parts(&daemon, &id, &centres, &areas, &split, None, None).await;
    let req = |k: usize, dt: f64| {
        let mut r = step(&id, dt, false, vec![3e4; split[k].len()]);
        r.part = part(k, 3);
        r
    };
    let time = |mut c: Client, id: String| async move {
        c.get_domain(proto::GetDomainRequest { domain_id: id }).await.unwrap().into_inner().domain.unwrap()
    };
    // Part 1 never comes: parts 0 and 2 are refused after the wait, naming it.
    let started = std::time::Instant::now();
    let (mut c0, mut c2) = (daemon.client().await, daemon.client().await);
    let (a, b) = tokio::join!(c0.step(req(0, 1.0)), c2.step(req(2, 1.0)));
    for e in [a.unwrap_err(), b.unwrap_err()] {
        assert_eq!(e.code(), Code::Aborted, "{e:?}");
        let info = e.get_error_details().error_info().cloned().unwrap();
        assert_eq!((info.reason.as_str(), info.metadata["missing_parts"].as_str()), ("PARTS_MISSING", "1"), "{info:?}");
        assert!(e.message().contains("missing parts: 1"), "{}", e.message());
    }
    assert!(started.elapsed() >= Duration::from_millis(450), "{:?}", started.elapsed());
    let dom = time(c.clone(), id.clone()).await;
    assert!(dom.time == 0.0 && dom.steps == 0, "{dom:?}");

    // Part 2's call is dropped while it waits (its rank killed): part 0,
    // waiting too, is refused at once, long before the wait would end.
    let mut c0 = daemon.client().await;
    let r0 = req(0, 1.0);
    let waiting = tokio::spawn(async move { c0.step(r0).await });
    let mut c2 = daemon.client().await;
    let r2 = req(2, 1.0);
    let killed = tokio::spawn(async move { c2.step(r2).await });
    tokio::time::sleep(Duration::from_millis(100)).await;
    let cut = std::time::Instant::now();
    killed.abort();
    let e = waiting.await.unwrap().unwrap_err();
    assert_eq!(e.code(), Code::Aborted, "{e:?}");
    let info = e.get_error_details().error_info().cloned().unwrap();
    assert_eq!(info.metadata["missing_parts"], "1,2", "{info:?}");
    assert!(cut.elapsed() < Duration::from_millis(300), "{:?}", cut.elapsed());

    // Every part arrives with a step of many explicit substeps; part 1 is
    // killed while it runs: the others get an error, and the domain is at
    // its committed state.
    let mut calls = Vec::new();
    for k in 0..3 {
        let mut ck = daemon.client().await;
        let r = req(k, 2.0e5);
        calls.push(tokio::spawn(async move { ck.step(r).await }));
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    calls[1].abort();
    for (k, call) in calls.into_iter().enumerate() {
        if k == 1 {
            continue;
        }
        let e = call.await.unwrap().unwrap_err();
        assert_eq!(e.code(), Code::Aborted, "part {k}: {e:?}");
    }
    let dom = time(c.clone(), id.clone()).await;
    assert!(dom.time == 0.0 && dom.steps == 0 && !dom.pending, "{dom:?}");
    // And the parts step again afterwards.
    let mut calls = Vec::new();
    for k in 0..3 {
        let mut ck = daemon.client().await;
        let r = req(k, 1.0);
        calls.push(tokio::spawn(async move { ck.step(r).await }));
    }
    for call in calls {
        assert_eq!(call.await.unwrap().unwrap().into_inner().time, 1.0);
    }
}

/// GetDomain after a Step has answered shows that step (the summary is
/// written before the answer, also with periodic saves); a Commit retried
/// after an applied one answers as it did; page tokens are only those issued.
#[tokio::test(flavor = "multi_thread")]
async fn answers_are_what_the_domain_is_and_retried_commits_and_bad_tokens_are_handled() {
    let d = dir();
    let state = d.path().join("state");
    let daemon = Daemon::start(d.path(), &["--state-dir", &common::daemon::s(state), "--save-every", "0.001"]);
    let mut c = daemon.client().await;
    let (id, n) = slab(&mut c, &slab_scene(0.05, 0.02, 0.02, 0.005)).await;
    for k in 0..20 {
        let r = c.step(step(&id, 0.25, false, vec![1e4; n])).await.unwrap().into_inner();
        let got = c.get_domain(proto::GetDomainRequest { domain_id: id.clone() }).await.unwrap().into_inner();
        assert_eq!(got.domain.unwrap().time, r.time, "step {k}");
    }
    c.step(step(&id, 0.25, true, vec![1e4; n])).await.unwrap();
    let first = c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap().into_inner();
    let again = c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap().into_inner();
    assert_eq!(first.domain, again.domain);
    c.step(step(&id, 0.25, false, vec![1e4; n])).await.unwrap();
    let e = c.commit(proto::CommitRequest { domain_id: id.clone(), part: None }).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition, "{e:?}");
    slab(&mut c, &slab_scene(0.05, 0.02, 0.02, 0.005)).await;
    let p = c.list_domains(proto::ListDomainsRequest { page_size: 1, page_token: String::new() }).await.unwrap();
    let token = p.into_inner().next_page_token;
    for bad in ["not-a-token".to_string(), format!("{token}x")] {
        let e = c.list_domains(proto::ListDomainsRequest { page_size: 1, page_token: bad }).await.unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    }
    let next = c.list_domains(proto::ListDomainsRequest { page_size: 1, page_token: token }).await.unwrap();
    assert_eq!(next.into_inner().domains.len(), 1);
}
