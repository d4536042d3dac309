//! The compute kernels. Each declares its bindings once, in binding order
//! (the WGSL variable and its access); the bind-group layout and every bind
//! group come from that declaration, and `tests/shaders.rs` checks it
//! against the shader's own declarations. The constants the host shares with
//! WGSL are defined here and prepended to every shader.

use std::borrow::Cow;

use super::context::GpuContext;
use crate::scene::Precision;

/// Workgroup size of every stage (a power of two: the tree sums halve it).
pub(crate) const WG: u32 = 256;
/// Slot of the scalar buffer `scal`: time step \[s\].
pub(crate) const S_DT: usize = 0;
/// Slot: θ dt \[s\].
pub(crate) const S_THETA_DT: usize = 1;
/// Slot: CG α.
pub(crate) const S_ALPHA: usize = 2;
/// Slot: CG β.
pub(crate) const S_BETA: usize = 3;
/// Slot: CG r·z.
pub(crate) const S_RZ: usize = 4;
/// Slot: CG r·r.
pub(crate) const S_RR: usize = 5;
/// Slot: CG b·b.
pub(crate) const S_BB: usize = 6;
/// Slot: θ of the θ-method.
pub(crate) const S_THETA: usize = 8;
/// Slot: first per-step record of the boundary power (then [`BATCH`] more).
pub(crate) const S_RECORD: usize = 16;
/// Explicit steps per submission (one boundary-power record each).
pub(crate) const BATCH: usize = 256;
/// Word of the `counter` buffer: the next boundary-power record.
pub(crate) const C_RECORD: usize = 0;
/// Word: raised when a state leaves the fixed-point range.
pub(crate) const C_RANGE: usize = 1;
/// Word: raised by a CG breakdown (p·Ap ≤ 0).
pub(crate) const C_BREAKDOWN: usize = 2;
/// Word: the stage of an RKL2 step that `rkl2_stage` runs next.
pub(crate) const C_STAGE: usize = 3;
/// Words of the `counter` buffer.
pub(crate) const COUNTER_WORDS: usize = 4;
/// |θ| above which the state is flagged as out of range \[K\]: the fixed-point
/// state holds ±2¹⁵ K = ±32 768 K, less a margin.
pub(crate) const RANGE: f64 = 32000.0;

/// The constants above as WGSL declarations.
fn wgsl_constants() -> String {
    let u = |name: &str, v: usize| format!("const {name}: u32 = {v}u;\n");
    [
        u("WG", WG as usize),
        u("S_DT", S_DT),
        u("S_THETA_DT", S_THETA_DT),
        u("S_ALPHA", S_ALPHA),
        u("S_BETA", S_BETA),
        u("S_RZ", S_RZ),
        u("S_RR", S_RR),
        u("S_BB", S_BB),
        u("S_THETA", S_THETA),
        u("S_RECORD", S_RECORD),
        u("C_RECORD", C_RECORD),
        u("C_RANGE", C_RANGE),
        u("C_BREAKDOWN", C_BREAKDOWN),
        u("C_STAGE", C_STAGE),
        format!("const RANGE: f32 = {RANGE:.1};\n"),
    ]
    .concat()
}

/// How a kernel uses one of its buffers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    Write,
}

/// One binding of a kernel: the WGSL variable (also the name of the buffer
/// bound to it unless a bind call substitutes another) and its access.
#[derive(Clone, Copy, Debug)]
pub struct Binding {
    /// Variable name in the shader.
    pub var: &'static str,
    /// Access.
    pub access: Access,
}

/// A kernel: its shader and its bindings in binding order.
#[derive(Clone, Copy, Debug)]
pub struct KernelDecl {
    /// Stage name (the shader file's).
    pub name: &'static str,
    /// WGSL source of the stage (without the prelude).
    pub source: &'static str,
    /// Bindings 0, 1, … of group 0.
    pub bindings: &'static [Binding],
    /// Override constants the host sets.
    pub overrides: &'static [&'static str],
}

const fn b(var: &'static str, access: Access) -> Binding {
    Binding { var, access }
}
use Access::{Read as R, Uniform as U, Write as W};

macro_rules! kernel {
    ($c:ident, $name:literal, [$($var:literal: $acc:ident),* $(,)?], [$($ov:literal),*]) => {
        pub(crate) const $c: KernelDecl = KernelDecl {
            name: $name,
            source: include_str!(concat!("../../../shaders/", $name, ".wgsl")),
            bindings: &[$(b($var, $acc)),*],
            overrides: &[$($ov),*],
        };
    };
}

kernel!(APPLY, "apply", ["sz": U, "grid": R, "cell": R, "offsets": R, "weights": R, "material": R, "pair_k": R,
    "row_ptr": R, "col": R, "val": R, "sink": R, "x": R, "y": W], ["MULTI_MATERIAL", "HAS_CLOSURE"]);
kernel!(EXPLICIT_UPDATE, "explicit_update", ["sz": U, "scal": R, "inv_cap": R, "power": R, "y": R, "hi": W, "lo": W,
    "th": W, "counter": W], []);
kernel!(ADD_INCREMENT, "add_increment", ["sz": U, "x": R, "hi": W, "lo": W, "th": W, "counter": W], []);
kernel!(SINK_POWER, "sink_power", ["sz": U, "scal": R, "sink": R, "th": R, "x": R, "partial": W], []);
kernel!(REDUCE, "reduce", ["sz": U, "partial": R, "scal": W, "counter": W], ["MODE", "SLOT"]);
kernel!(CG_INIT, "cg_init", ["sz": U, "scal": R, "power": R, "y": R, "minv": R, "x": W, "r": W, "p": W,
    "partial_rz": W, "partial_rr": W], []);
kernel!(CG_AP, "cg_ap", ["sz": U, "scal": R, "cap": R, "p": R, "y": R, "ap": W, "partial": W], []);
kernel!(CG_STEP, "cg_step", ["sz": U, "scal": R, "minv": R, "p": R, "ap": R, "x": W, "r": W, "z": W,
    "partial_rz": W, "partial_rr": W], []);
kernel!(CG_DIRECTION, "cg_direction", ["sz": U, "scal": R, "z": R, "p": W], []);
kernel!(READOUT, "readout", ["sz": U, "ro_ptr": R, "ro_particle": R, "ro_weight": R, "th": R, "ro_out": W], []);
kernel!(ENERGY_PARTIAL, "energy_partial", ["sz": U, "material": R, "volume_weight": R, "hi": R, "lo": R, "energy_partial": W],
    ["MULTI_MATERIAL"]);
kernel!(RKL2_FIRST, "rkl2_first", ["sz": U, "coef": R, "inv_cap": R, "power": R, "y": R, "l0": W, "d0": W, "d1": W], []);
kernel!(RKL2_STAGE, "rkl2_stage", ["sz": U, "coef": R, "counter": R, "inv_cap": R, "y": R, "l0": R, "d1": R, "d2": R,
    "d": W, "rate": R], []);
kernel!(RKL2_NEXT, "rkl2_next", ["counter": W], []);
kernel!(ENERGY_TOTAL, "energy_total", ["sz": U, "energy_partial": R, "energy_out": W], []);

/// Every kernel.
pub const KERNELS: [KernelDecl; 15] = [
    APPLY,
    EXPLICIT_UPDATE,
    ADD_INCREMENT,
    SINK_POWER,
    REDUCE,
    CG_INIT,
    CG_AP,
    CG_STEP,
    CG_DIRECTION,
    READOUT,
    ENERGY_PARTIAL,
    ENERGY_TOTAL,
    RKL2_FIRST,
    RKL2_STAGE,
    RKL2_NEXT,
];

/// The declarations every stage shares (`shaders/common.wgsl`).
pub(crate) const COMMON: &str = include_str!("../../../shaders/common.wgsl");

/// The full WGSL source of a kernel for a precision: the `real` alias, the
/// shared constants, the common declarations, the stage.
pub fn shader_source(kernel: &KernelDecl, precision: Precision) -> String {
    let alias = match precision {
        Precision::F32 => "alias real = f32;\n",
        Precision::F64 => "alias real = f64;\n",
    };
    format!("{alias}{}{COMMON}\n{}", wgsl_constants(), kernel.source)
}

/// Host mirror of `struct Sizes` in `shaders/common.wgsl` (checked by the naga test).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Sizes {
    /// Particles.
    pub n: u32,
    /// Support offsets.
    pub n_offsets: u32,
    /// Materials.
    pub materials: u32,
    /// Workgroups of a reduction's first stage.
    pub groups: u32,
}

/// A kernel built for a device: its pipeline and bind-group layout.
pub(crate) struct Kernel {
    decl: KernelDecl,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl Kernel {
    /// Compiles `decl` with override `constants` (every name must be declared).
    pub(crate) fn new(ctx: &GpuContext, decl: KernelDecl, precision: Precision, constants: &[(&str, f64)]) -> Kernel {
        debug_assert!(constants.iter().all(|(n, _)| decl.overrides.contains(n)), "{}: undeclared override", decl.name);
        let dev = &ctx.device;
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(decl.name),
            source: wgpu::ShaderSource::Wgsl(Cow::Owned(shader_source(&decl, precision))),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = decl
            .bindings
            .iter()
            .enumerate()
            .map(|(k, bd)| wgpu::BindGroupLayoutEntry {
                binding: k as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: match bd.access {
                        Access::Uniform => wgpu::BufferBindingType::Uniform,
                        Access::Read => wgpu::BufferBindingType::Storage { read_only: true },
                        Access::Write => wgpu::BufferBindingType::Storage { read_only: false },
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = dev
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(decl.name), entries: &entries });
        let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(decl.name),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(decl.name),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        Kernel { decl, pipeline, layout }
    }

    /// A bind group: each declared variable gets the buffer `resolve` names for it.
    pub(crate) fn bind<'a>(&self, ctx: &GpuContext, resolve: impl Fn(&str) -> &'a wgpu::Buffer) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = self
            .decl
            .bindings
            .iter()
            .enumerate()
            .map(|(k, bd)| wgpu::BindGroupEntry { binding: k as u32, resource: resolve(bd.var).as_entire_binding() })
            .collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.decl.name),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// Records a dispatch of `groups` workgroups.
    pub(crate) fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, bg: &wgpu::BindGroup, groups: u32) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bg, &[]);
        pass.dispatch_workgroups(groups, 1, 1);
    }
}
