//! Every WGSL stage validated by naga in both precisions, and the host-side
//! uniform layout checked against the shader's, without any GPU.

use calor::backend::gpu::{shader_source, Sizes, SHADERS};
use calor::scene::Precision;

fn module(stage: &str, precision: Precision) -> naga::Module {
    let src = shader_source(stage, precision);
    naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{stage} ({precision}): {}", e.emit_to_string(&src)))
}

#[test]
fn every_stage_validates_in_f32_and_f64() {
    for (stage, _) in &SHADERS[1..] {
        for precision in [Precision::F32, Precision::F64] {
            let m = module(stage, precision);
            let caps = match precision {
                Precision::F32 => naga::valid::Capabilities::empty(),
                Precision::F64 => naga::valid::Capabilities::FLOAT64,
            };
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
                .validate(&m)
                .unwrap_or_else(|e| panic!("{stage} ({precision}): {e:?}"));
            assert!(m.entry_points.iter().any(|e| e.name == "main"), "{stage}: no `main`");
        }
        // f64 must be refused without the capability: the alias really switches precision.
        let m = module(stage, Precision::F64);
        let uses_real = shader_source(stage, Precision::F64).contains("real");
        if uses_real {
            assert!(
                naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
                    .validate(&m)
                    .is_err(),
                "{stage}: f64 accepted without FLOAT64"
            );
        }
    }
}

#[test]
fn sizes_uniform_matches_the_host_struct() {
    let m = module("apply", Precision::F32);
    let (_, ty) = m.types.iter().find(|(_, t)| t.name.as_deref() == Some("Sizes")).expect("struct Sizes");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("Sizes is not a struct") };
    assert_eq!(*span as usize, std::mem::size_of::<Sizes>());
    let names: Vec<(&str, u32)> = members.iter().map(|mb| (mb.name.as_deref().unwrap_or(""), mb.offset)).collect();
    let host = Sizes::default();
    let base = &host as *const Sizes as usize;
    let off = |p: *const u32| (p as usize - base) as u32;
    assert_eq!(
        names,
        vec![
            ("n", off(&host.n)),
            ("n_offsets", off(&host.n_offsets)),
            ("materials", off(&host.materials)),
            ("groups", off(&host.groups)),
        ]
    );
}

#[test]
fn override_constants_the_host_sets_exist() {
    for (stage, names) in [("apply", &["MULTI_MATERIAL", "HAS_CLOSURE"][..]), ("reduce", &["MODE", "SLOT"][..])] {
        let m = module(stage, Precision::F32);
        for n in names {
            assert!(m.overrides.iter().any(|(_, o)| o.name.as_deref() == Some(*n)), "{stage}: no override {n}");
        }
    }
}
