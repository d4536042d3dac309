//! Every WGSL stage validated by naga in both precisions, each kernel's
//! declared bindings checked against the shader's own declarations, and the
//! host-side uniform layout checked against the shader's, without any GPU.

use calor::backend::gpu::kernels::{shader_source, Access, KernelDecl, Sizes, KERNELS};
use calor::scene::Precision;

fn module(k: &KernelDecl, precision: Precision) -> naga::Module {
    let src = shader_source(k, precision);
    naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{} ({precision}): {}", k.name, e.emit_to_string(&src)))
}

#[test]
fn every_stage_validates_in_f32_and_f64() {
    for k in &KERNELS {
        for precision in [Precision::F32, Precision::F64] {
            let m = module(k, precision);
            let caps = match precision {
                Precision::F32 => naga::valid::Capabilities::empty(),
                Precision::F64 => naga::valid::Capabilities::FLOAT64,
            };
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
                .validate(&m)
                .unwrap_or_else(|e| panic!("{} ({precision}): {e:?}", k.name));
            assert!(m.entry_points.iter().any(|e| e.name == "main"), "{}: no `main`", k.name);
        }
        // f64 must be refused without the capability where the stage uses
        // `real`: the alias really switches precision.
        if k.source.contains("real") {
            let m = module(k, Precision::F64);
            assert!(
                naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
                    .validate(&m)
                    .is_err(),
                "{}: f64 accepted without FLOAT64",
                k.name
            );
        }
    }
}

#[test]
fn every_shader_file_is_a_declared_kernel() {
    let mut files: Vec<String> = std::fs::read_dir("shaders")
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter_map(|n| n.strip_suffix(".wgsl").map(str::to_string))
        .filter(|n| n != "common")
        .collect();
    files.sort();
    let mut declared: Vec<String> = KERNELS.iter().map(|k| k.name.to_string()).collect();
    declared.sort();
    assert_eq!(files, declared);
}

#[test]
fn declared_bindings_match_the_shaders() {
    for k in &KERNELS {
        let m = module(k, Precision::F32);
        let mut vars: Vec<(u32, String, Access)> = m
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let b = g.binding.as_ref()?;
                assert_eq!(b.group, 0, "{}: group {}", k.name, b.group);
                let access = match g.space {
                    naga::AddressSpace::Uniform => Access::Uniform,
                    naga::AddressSpace::Storage { access } if access.contains(naga::StorageAccess::STORE) => {
                        Access::Write
                    }
                    naga::AddressSpace::Storage { .. } => Access::Read,
                    other => panic!("{}: binding in {other:?}", k.name),
                };
                Some((b.binding, g.name.clone().unwrap_or_default(), access))
            })
            .collect();
        vars.sort_by_key(|v| v.0);
        let declared: Vec<(u32, String, Access)> =
            k.bindings.iter().enumerate().map(|(i, b)| (i as u32, b.var.to_string(), b.access)).collect();
        assert_eq!(vars, declared, "{}", k.name);
        for n in k.overrides {
            assert!(m.overrides.iter().any(|(_, o)| o.name.as_deref() == Some(*n)), "{}: no override {n}", k.name);
        }
        assert_eq!(m.overrides.len(), k.overrides.len(), "{}: undeclared overrides", k.name);
    }
}

#[test]
fn sizes_uniform_matches_the_host_struct() {
    let m = module(&KERNELS[0], Precision::F32);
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
