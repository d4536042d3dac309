//! The wgpu backend: the whole state resident on the device, every step run
//! there, and only a few scalars (CG residuals, boundary-power records) read
//! back. Shaders are in `shaders/`, one file per stage, over the same split
//! operator as the CPU reference ([`crate::model::Operator`]).
//!
//! The state is kept as 64-bit fixed point (2⁻⁴⁸ K units, integer adds), so
//! that no increment is lost in f32 whatever the shader compiler folds; a real
//! copy of it feeds the operator.
//!
//! Precision: f32 everywhere; f64 where the adapter has SHADER_F64. Shader
//! variants are chosen from the scene with override constants: a single
//! material, or a scene without closure rows, runs no code for them, and
//! buffers the scene does not need are 4-byte placeholders.

use std::borrow::Cow;

use bytemuck::Pod;

use super::cpu::Real;
use super::{Backend, SolveReport};
use crate::error::{CalorError, Result};
use crate::model::Model;
use crate::scene::Precision;

/// Workgroup size of every stage.
const WG: u32 = 256;
/// Slots of the scalar buffer (see `shaders/common.wgsl`).
const S_DT: usize = 0;
const S_THETA_DT: usize = 1;
const S_RR: usize = 5;
const S_BB: usize = 6;
const S_THETA: usize = 8;
const S_RECORD: usize = 16;
/// Explicit steps per submission (one boundary-power record each).
const BATCH: usize = 256;
/// CG iterations between two residual checks on the host.
const CHECK_EVERY: usize = 8;

/// The shader sources, in the order of [`Stage`].
pub const SHADERS: [(&str, &str); 11] = [
    ("common", include_str!("../../shaders/common.wgsl")),
    ("apply", include_str!("../../shaders/apply.wgsl")),
    ("explicit_update", include_str!("../../shaders/explicit_update.wgsl")),
    ("add_increment", include_str!("../../shaders/add_increment.wgsl")),
    ("sink_power", include_str!("../../shaders/sink_power.wgsl")),
    ("reduce", include_str!("../../shaders/reduce.wgsl")),
    ("cg_init", include_str!("../../shaders/cg_init.wgsl")),
    ("cg_ap", include_str!("../../shaders/cg_ap.wgsl")),
    ("cg_step", include_str!("../../shaders/cg_step.wgsl")),
    ("cg_direction", include_str!("../../shaders/cg_direction.wgsl")),
    ("gather", include_str!("../../shaders/gather.wgsl")),
];

/// The full WGSL source of a stage for a precision: the `real` alias, the
/// common declarations, the stage.
pub fn shader_source(stage: &str, precision: Precision) -> String {
    let alias = match precision {
        Precision::F32 => "alias real = f32;\n",
        Precision::F64 => "alias real = f64;\n",
    };
    let body = SHADERS.iter().find(|(n, _)| *n == stage).map(|x| x.1).expect("known stage");
    format!("{alias}{}\n{body}", SHADERS[0].1)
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

/// An adapter and its device.
#[derive(Clone)]
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// What the adapter is.
    pub info: wgpu::AdapterInfo,
    /// Whether f64 shaders are available.
    pub f64: bool,
    limits: wgpu::Limits,
}

/// The process's one device (see [`GpuContext::shared`]), or why there is none.
static SHARED: std::sync::OnceLock<std::result::Result<GpuContext, String>> = std::sync::OnceLock::new();

impl GpuContext {
    /// The process's device, opened on first use and shared by every domain
    /// after it (a daemon holding many domains opens the GPU once; wgpu's
    /// device and queue are shared handles, safe across threads). An adapter
    /// that failed to open is reported the same way every time.
    pub fn shared() -> Result<GpuContext> {
        SHARED
            .get_or_init(|| {
                GpuContext::new().map_err(|e| match e {
                    CalorError::BackendUnavailable { reason, .. } => reason,
                    e => e.to_string(),
                })
            })
            .clone()
            .map_err(|reason| CalorError::BackendUnavailable { backend: "gpu".into(), reason })
    }

    /// The best adapter of this machine, or why there is none (a new device each call).
    pub fn new() -> Result<GpuContext> {
        let unavailable = |reason: String| CalorError::BackendUnavailable { backend: "gpu".into(), reason };
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| unavailable(format!("no adapter: {e}")))?;
        let info = adapter.get_info();
        let f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("calor"),
            required_features: if f64 { wgpu::Features::SHADER_F64 } else { wgpu::Features::empty() },
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| unavailable(format!("{}: {e}", info.name)))?;
        Ok(GpuContext { device, queue, info, f64, limits })
    }

    /// Whether the adapter is a software rasteriser on the CPU (llvmpipe).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }
}

#[derive(Clone, Copy)]
enum Bind {
    Uniform,
    Read,
    Write,
}

struct Stage {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl Stage {
    fn new(ctx: &GpuContext, name: &str, precision: Precision, binds: &[Bind], constants: &[(&str, f64)]) -> Stage {
        let dev = &ctx.device;
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(Cow::Owned(shader_source(name, precision))),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = binds
            .iter()
            .enumerate()
            .map(|(k, b)| wgpu::BindGroupLayoutEntry {
                binding: k as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: match b {
                    Bind::Uniform => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    Bind::Read | Bind::Write => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: matches!(b, Bind::Read) },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                },
                count: None,
            })
            .collect();
        let layout =
            dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(name), entries: &entries });
        let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(name),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        Stage { pipeline, layout }
    }

    fn bind(&self, ctx: &GpuContext, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(k, b)| wgpu::BindGroupEntry { binding: k as u32, resource: b.as_entire_binding() })
            .collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.layout,
            entries: &entries,
        })
    }
}

/// The resident domain on a device.
pub struct GpuBackend<R: Real + Pod> {
    ctx: GpuContext,
    n: usize,
    groups: u32,
    has_sink: bool,
    t_ref: f64,
    capacity: Vec<f64>,
    initial: Vec<f64>,
    diag: Vec<f64>,
    excess: Vec<f64>,
    robin: Vec<f64>,
    /// Σ of the uploaded power (as rounded to R) [W].
    power_sum: f64,
    bytes: usize,
    b_sink: wgpu::Buffer,
    b_power: wgpu::Buffer,
    b_minv: wgpu::Buffer,
    b_hi: wgpu::Buffer,
    b_lo: wgpu::Buffer,
    b_th: wgpu::Buffer,
    b_scal: wgpu::Buffer,
    b_counter: wgpu::Buffer,
    b_staging: wgpu::Buffer,
    b_stage_state: wgpu::Buffer,
    b_stage_flag: wgpu::Buffer,
    st_apply: Stage,
    st_update: Stage,
    st_increment: Stage,
    st_sink: Stage,
    st_reduce: [Stage; 6],
    st_cg_init: Stage,
    st_cg_ap: Stage,
    st_cg_step: Stage,
    st_cg_dir: Stage,
    st_gather: Stage,
    b_sizes: wgpu::Buffer,
    bg_apply_state: wgpu::BindGroup,
    bg_apply_p: wgpu::BindGroup,
    bg_update: wgpu::BindGroup,
    bg_increment: wgpu::BindGroup,
    bg_sink: wgpu::BindGroup,
    bg_reduce: [wgpu::BindGroup; 6],
    bg_cg_init: wgpu::BindGroup,
    bg_cg_ap: wgpu::BindGroup,
    bg_cg_step: wgpu::BindGroup,
    bg_cg_dir: wgpu::BindGroup,
    _marker: std::marker::PhantomData<R>,
}

/// Units of the fixed-point state: 2⁻⁴⁸ K (see `shaders/common.wgsl`);
/// |T − T_ref| must stay below 2¹⁵ K = 32 768 K.
const FIXED_UNIT: f64 = 1.0 / (1u64 << 48) as f64;

/// θ [K] to the fixed-point (hi, lo) pairs of the device state.
pub fn to_fixed(theta: &[f64]) -> (Vec<i32>, Vec<u32>) {
    theta
        .iter()
        .map(|&t| {
            let q = (t / FIXED_UNIT).round() as i64;
            ((q >> 32) as i32, q as u32)
        })
        .unzip()
}

/// A fixed-point (hi, lo) pair to θ [K].
pub fn from_fixed(hi: i32, lo: u32) -> f64 {
    (((hi as i64) << 32) | lo as i64) as f64 * FIXED_UNIT
}

/// Reduction variants: (mode, slot, which partial buffer: 0 = a, 1 = b).
const REDUCE: [(u32, usize, usize); 6] = [
    (0, 4, 0), // r·z at start → S_RZ
    (0, S_BB, 1),
    (2, 0, 0), // p·Ap → α
    (1, 0, 0), // new r·z → β, S_RZ
    (0, S_RR, 1),
    (3, 0, 0), // boundary-power record (one per explicit step; one per implicit step)
];

impl<R: Real + Pod> GpuBackend<R> {
    /// Uploads a model onto `ctx`'s device.
    pub fn new(ctx: GpuContext, model: &Model) -> Result<Self> {
        let precision = R::PRECISION;
        if precision == Precision::F64 && !ctx.f64 {
            return Err(CalorError::BackendUnavailable {
                backend: "gpu".into(),
                reason: format!("adapter {} has no SHADER_F64; use precision = \"f32\"", ctx.info.name),
            });
        }
        let op = &model.op;
        let n = model.len();
        let spread = model.initial.iter().map(|t| (t - model.t_ref).abs()).fold(0.0, f64::max);
        if spread >= 32000.0 {
            return Err(CalorError::BackendUnavailable {
                backend: "gpu".into(),
                reason: format!(
                    "initial temperatures reach {spread:.0} K from their mean {:.1} K; the GPU state holds ±32 000 K",
                    model.t_ref
                ),
            });
        }
        let groups = (n as u32).div_ceil(WG);
        if groups > ctx.limits.max_compute_workgroups_per_dimension {
            return Err(CalorError::BackendUnavailable {
                backend: "gpu".into(),
                reason: format!(
                    "{n} particles exceed one dispatch ({} workgroups of {WG})",
                    ctx.limits.max_compute_workgroups_per_dimension
                ),
            });
        }
        let mut bytes = 0usize;
        let max_binding = ctx.limits.max_storage_buffer_binding_size;
        let mut make = |label: &str, data: &[u8], usage: wgpu::BufferUsages| -> Result<wgpu::Buffer> {
            let size = data.len().max(4) as u64;
            if size > max_binding {
                return Err(CalorError::BackendUnavailable {
                    backend: "gpu".into(),
                    reason: format!(
                        "`{label}` needs {size} bytes, above the adapter's {max_binding} per storage binding"
                    ),
                });
            }
            bytes += size as usize;
            let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.div_ceil(4) * 4,
                usage,
                mapped_at_creation: false,
            });
            if !data.is_empty() {
                ctx.queue.write_buffer(&buf, 0, data);
            }
            Ok(buf)
        };
        let st = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        let rv = |v: &[f64]| -> Vec<R> { v.iter().map(|&x| R::from_f64(x)).collect() };
        let zeros = vec![R::default(); n];
        let zb: &[u8] = bytemuck::cast_slice(&zeros);
        let multi = op.materials > 1;
        let has_closure = !op.col.is_empty();
        let sizes = Sizes { n: n as u32, n_offsets: op.offsets.len() as u32, materials: op.materials as u32, groups };
        let b_sizes =
            make("sizes", bytemuck::bytes_of(&sizes), wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST)?;
        let b_grid = make("grid", bytemuck::cast_slice(&op.grid), st)?;
        let b_cell = make("cell", bytemuck::cast_slice(&op.cell), st)?;
        let b_offsets = make("offsets", bytemuck::cast_slice(&op.offsets), st)?;
        let b_weights = make("weights", bytemuck::cast_slice(&rv(&op.weights)), st)?;
        let b_material = make("material", if multi { bytemuck::cast_slice(&op.material) } else { &[] }, st)?;
        let b_pair_k = make("pair_k", bytemuck::cast_slice(&rv(&op.pair_k)), st)?;
        let row_ptr: Vec<u32> = op.row_ptr.iter().map(|&x| x as u32).collect();
        let b_row_ptr = make("row_ptr", if has_closure { bytemuck::cast_slice(&row_ptr) } else { &[] }, st)?;
        let b_col = make("col", bytemuck::cast_slice(&op.col), st)?;
        let b_val = make("val", bytemuck::cast_slice(&rv(&op.val)), st)?;
        let b_sink = make("sink", zb, st)?;
        let b_power = make("power", zb, st)?;
        let inv_cap: Vec<f64> = model.capacity.iter().map(|c| 1.0 / c).collect();
        let b_inv_cap = make("inv_cap", bytemuck::cast_slice(&rv(&inv_cap)), st)?;
        let b_cap = make("cap", bytemuck::cast_slice(&rv(&model.capacity)), st)?;
        let b_minv = make("minv", zb, st)?;
        let theta0: Vec<f64> = model.initial.iter().map(|t| t - model.t_ref).collect();
        let (hi, lo) = to_fixed(&theta0);
        let b_hi = make("hi", bytemuck::cast_slice(&hi), st)?;
        let b_lo = make("lo", bytemuck::cast_slice(&lo), st)?;
        let b_th = make("th", bytemuck::cast_slice(&rv(&theta0)), st)?;
        let b_y = make("y", zb, st)?;
        let b_x = make("x", zb, st)?;
        let b_r = make("r", zb, st)?;
        let b_p = make("p", zb, st)?;
        let b_z = make("z", zb, st)?;
        let b_ap = make("ap", zb, st)?;
        let pz = vec![R::default(); groups as usize];
        let b_pa = make("partial_a", bytemuck::cast_slice(&pz), st)?;
        let b_pb = make("partial_b", bytemuck::cast_slice(&pz), st)?;
        let scal = vec![R::default(); S_RECORD + BATCH];
        let b_scal = make("scal", bytemuck::cast_slice(&scal), st)?;
        let b_counter = make("counter", &[0u8; 8], st)?;
        let sz = std::mem::size_of::<R>() as u64;
        let b_staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size: (S_RECORD + BATCH) as u64 * sz,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let b_stage_flag = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging_flag"),
            size: 8,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let b_stage_state = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging_state"),
            size: (8 * n as u64).max(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });

        use Bind::*;
        let c_apply =
            [("MULTI_MATERIAL", if multi { 1.0 } else { 0.0 }), ("HAS_CLOSURE", if has_closure { 1.0 } else { 0.0 })];
        let st_apply = Stage::new(
            &ctx,
            "apply",
            precision,
            &[Uniform, Read, Read, Read, Read, Read, Read, Read, Read, Read, Read, Read, Write],
            &c_apply,
        );
        let st_update = Stage::new(
            &ctx,
            "explicit_update",
            precision,
            &[Uniform, Read, Read, Read, Read, Write, Write, Write, Write],
            &[],
        );
        let st_increment =
            Stage::new(&ctx, "add_increment", precision, &[Uniform, Read, Write, Write, Write, Write], &[]);
        let st_sink = Stage::new(&ctx, "sink_power", precision, &[Uniform, Read, Read, Read, Read, Write], &[]);
        let reduce_binds = [Uniform, Read, Write, Write];
        let st_reduce = REDUCE.map(|(mode, slot, _)| {
            Stage::new(&ctx, "reduce", precision, &reduce_binds, &[("MODE", mode as f64), ("SLOT", slot as f64)])
        });
        let st_cg_init = Stage::new(
            &ctx,
            "cg_init",
            precision,
            &[Uniform, Read, Read, Read, Read, Write, Write, Write, Write, Write],
            &[],
        );
        let st_cg_ap = Stage::new(&ctx, "cg_ap", precision, &[Uniform, Read, Read, Read, Read, Write, Write], &[]);
        let st_cg_step = Stage::new(
            &ctx,
            "cg_step",
            precision,
            &[Uniform, Read, Read, Read, Read, Write, Write, Write, Write, Write],
            &[],
        );
        let st_cg_dir = Stage::new(&ctx, "cg_direction", precision, &[Uniform, Read, Read, Write], &[]);
        let st_gather = Stage::new(&ctx, "gather", precision, &[Uniform, Read, Read, Read, Write, Write], &[]);

        let apply_with = |x: &wgpu::Buffer| {
            st_apply.bind(
                &ctx,
                &[
                    &b_sizes,
                    &b_grid,
                    &b_cell,
                    &b_offsets,
                    &b_weights,
                    &b_material,
                    &b_pair_k,
                    &b_row_ptr,
                    &b_col,
                    &b_val,
                    &b_sink,
                    x,
                    &b_y,
                ],
            )
        };
        let bg_apply_state = apply_with(&b_th);
        let bg_apply_p = apply_with(&b_p);
        let bg_update =
            st_update.bind(&ctx, &[&b_sizes, &b_scal, &b_inv_cap, &b_power, &b_y, &b_hi, &b_lo, &b_th, &b_counter]);
        let bg_increment = st_increment.bind(&ctx, &[&b_sizes, &b_x, &b_hi, &b_lo, &b_th, &b_counter]);
        let bg_sink = st_sink.bind(&ctx, &[&b_sizes, &b_scal, &b_sink, &b_th, &b_x, &b_pa]);
        let bg_reduce = [0, 1, 2, 3, 4, 5].map(|k| {
            let part = if REDUCE[k].2 == 0 { &b_pa } else { &b_pb };
            st_reduce[k].bind(&ctx, &[&b_sizes, part, &b_scal, &b_counter])
        });
        let bg_cg_init =
            st_cg_init.bind(&ctx, &[&b_sizes, &b_scal, &b_power, &b_y, &b_minv, &b_x, &b_r, &b_p, &b_pa, &b_pb]);
        let bg_cg_ap = st_cg_ap.bind(&ctx, &[&b_sizes, &b_scal, &b_cap, &b_p, &b_y, &b_ap, &b_pa]);
        let bg_cg_step =
            st_cg_step.bind(&ctx, &[&b_sizes, &b_scal, &b_minv, &b_p, &b_ap, &b_x, &b_r, &b_z, &b_pa, &b_pb]);
        let bg_cg_dir = st_cg_dir.bind(&ctx, &[&b_sizes, &b_scal, &b_z, &b_p]);

        let mut b = GpuBackend {
            n,
            groups,
            has_sink: false,
            t_ref: model.t_ref,
            capacity: model.capacity.clone(),
            initial: model.initial.clone(),
            diag: op.diag.clone(),
            excess: op.excess.clone(),
            robin: vec![0.0; n],
            power_sum: 0.0,
            bytes,
            b_sink,
            b_power,
            b_minv,
            b_hi,
            b_lo,
            b_th,
            b_scal,
            b_counter,
            b_staging,
            b_stage_state,
            b_stage_flag,
            st_apply,
            st_update,
            st_increment,
            st_sink,
            st_reduce,
            st_cg_init,
            st_cg_ap,
            st_cg_step,
            st_cg_dir,
            st_gather,
            b_sizes,
            bg_apply_state,
            bg_apply_p,
            bg_update,
            bg_increment,
            bg_sink,
            bg_reduce,
            bg_cg_init,
            bg_cg_ap,
            bg_cg_step,
            bg_cg_dir,
            ctx,
            _marker: std::marker::PhantomData,
        };
        let (f, d) = model.load();
        b.set_load(&f, &d);
        Ok(b)
    }

    fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, stage: &Stage, bg: &wgpu::BindGroup, groups: u32) {
        pass.set_pipeline(&stage.pipeline);
        pass.set_bind_group(0, bg, &[]);
        pass.dispatch_workgroups(groups, 1, 1);
    }

    fn write_scalars(&self, values: &[(usize, f64)]) {
        for &(slot, v) in values {
            let r = R::from_f64(v);
            self.ctx.queue.write_buffer(&self.b_scal, (slot * std::mem::size_of::<R>()) as u64, bytemuck::bytes_of(&r));
        }
    }

    /// Submits `encoder` (or nothing) and reads `count` scalars of `scal`
    /// from slot 0 and the out-of-range flag the update stages raise.
    fn read_scalars(&self, encoder: Option<wgpu::CommandEncoder>, count: usize) -> Result<Vec<f64>> {
        let sz = std::mem::size_of::<R>() as u64;
        let mut enc = encoder.unwrap_or_else(|| self.ctx.device.create_command_encoder(&Default::default()));
        let bytes = count as u64 * sz;
        if bytes > 0 {
            enc.copy_buffer_to_buffer(&self.b_scal, 0, &self.b_staging, 0, bytes);
        }
        enc.copy_buffer_to_buffer(&self.b_counter, 0, &self.b_stage_flag, 0, 8);
        self.ctx.queue.submit([enc.finish()]);
        let flag = self.map_read(&self.b_stage_flag, 8);
        if bytemuck::cast_slice::<u8, u32>(&flag)[1] != 0 {
            return Err(CalorError::StateRange { limit: 32000.0, t_ref: self.t_ref });
        }
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let out = self.map_read(&self.b_staging, bytes);
        let v: &[R] = bytemuck::cast_slice(&out);
        Ok(v.iter().map(|x| x.to_f64()).collect())
    }

    fn map_read(&self, buf: &wgpu::Buffer, size: u64) -> Vec<u8> {
        let slice = buf.slice(0..size);
        slice.map_async(wgpu::MapMode::Read, |r| r.expect("mapping a staging buffer"));
        self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("device poll");
        let data = slice.get_mapped_range().expect("mapped range").to_vec();
        buf.unmap();
        data
    }

    /// θ = T − T_ref of every particle, from the fixed-point state.
    fn state(&self) -> Vec<f64> {
        let sz = (self.n * 4) as u64;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&self.b_hi, 0, &self.b_stage_state, 0, sz);
        enc.copy_buffer_to_buffer(&self.b_lo, 0, &self.b_stage_state, sz, sz);
        self.ctx.queue.submit([enc.finish()]);
        let raw = self.map_read(&self.b_stage_state, 2 * sz);
        let hi: &[i32] = bytemuck::cast_slice(&raw[..sz as usize]);
        let lo: &[u32] = bytemuck::cast_slice(&raw[sz as usize..]);
        hi.iter().zip(lo).map(|(&h, &l)| from_fixed(h, l)).collect()
    }

    fn gather_fixed(&self, indices: &[u32]) -> Vec<f64> {
        if indices.is_empty() {
            return Vec::new();
        }
        let dev = &self.ctx.device;
        let m = indices.len() as u64;
        let make = |size: u64, usage| {
            dev.create_buffer(&wgpu::BufferDescriptor { label: Some("gather"), size, usage, mapped_at_creation: false })
        };
        let st = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        let b_idx = make(4 * m, st);
        self.ctx.queue.write_buffer(&b_idx, 0, bytemuck::cast_slice(indices));
        let (b_oh, b_ol) = (make(4 * m, st), make(4 * m, st));
        let b_read = make(8 * m, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let bg = self.st_gather.bind(&self.ctx, &[&self.b_sizes, &b_idx, &self.b_hi, &self.b_lo, &b_oh, &b_ol]);
        let mut enc = dev.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.dispatch(&mut pass, &self.st_gather, &bg, (m as u32).div_ceil(WG));
        }
        enc.copy_buffer_to_buffer(&b_oh, 0, &b_read, 0, 4 * m);
        enc.copy_buffer_to_buffer(&b_ol, 0, &b_read, 4 * m, 4 * m);
        self.ctx.queue.submit([enc.finish()]);
        let raw = self.map_read(&b_read, 8 * m);
        let hi: &[i32] = bytemuck::cast_slice(&raw[..4 * m as usize]);
        let lo: &[u32] = bytemuck::cast_slice(&raw[4 * m as usize..]);
        hi.iter().zip(lo).map(|(&h, &l)| self.t_ref + from_fixed(h, l)).collect()
    }

    /// Adapter name and whether it is a software one.
    pub fn adapter(&self) -> (&str, bool) {
        (&self.ctx.info.name, self.ctx.is_software())
    }
}

impl<R: Real + Pod> Backend for GpuBackend<R> {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn precision(&self) -> Precision {
        R::PRECISION
    }

    fn set_load(&mut self, power: &[f64], robin: &[f64]) {
        let mut sink = Vec::with_capacity(self.n);
        let mut pw = Vec::with_capacity(self.n);
        let mut has_sink = false;
        for i in 0..self.n {
            let e = self.excess[i] + robin[i];
            has_sink |= e != 0.0;
            sink.push(R::from_f64(e));
            pw.push(R::from_f64(power[i] - e * self.t_ref));
        }
        self.power_sum = pw.iter().map(|x| x.to_f64()).sum();
        self.has_sink = has_sink;
        self.robin = robin.to_vec();
        self.ctx.queue.write_buffer(&self.b_sink, 0, bytemuck::cast_slice(&sink));
        self.ctx.queue.write_buffer(&self.b_power, 0, bytemuck::cast_slice(&pw));
    }

    fn explicit_steps(&mut self, dt: f64, n: usize) -> Result<f64> {
        let mut heat = 0.0;
        let mut left = n;
        self.write_scalars(&[(S_DT, dt), (S_THETA, 0.0)]);
        while left > 0 {
            let k = left.min(BATCH);
            self.ctx.queue.write_buffer(&self.b_counter, 0, &[0u8; 4]);
            let mut enc = self.ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                for _ in 0..k {
                    self.dispatch(&mut pass, &self.st_apply, &self.bg_apply_state, self.groups);
                    if self.has_sink {
                        self.dispatch(&mut pass, &self.st_sink, &self.bg_sink, self.groups);
                        self.dispatch(&mut pass, &self.st_reduce[5], &self.bg_reduce[5], 1);
                    }
                    self.dispatch(&mut pass, &self.st_update, &self.bg_update, self.groups);
                }
            }
            let rec = self.read_scalars(Some(enc), if self.has_sink { S_RECORD + k } else { 0 })?;
            if self.has_sink {
                heat += rec[S_RECORD..].iter().map(|s| dt * (self.power_sum - s)).sum::<f64>();
            } else {
                heat += k as f64 * dt * self.power_sum;
            }
            left -= k;
        }
        Ok(heat)
    }

    fn theta_step(&mut self, dt: f64, theta: f64, tol: f64, max_iter: usize) -> Result<SolveReport> {
        let minv: Vec<R> = (0..self.n)
            .map(|i| R::from_f64(1.0 / (self.capacity[i] + theta * dt * (self.diag[i] + self.robin[i]))))
            .collect();
        self.ctx.queue.write_buffer(&self.b_minv, 0, bytemuck::cast_slice(&minv));
        self.write_scalars(&[(S_DT, dt), (S_THETA_DT, theta * dt), (S_THETA, theta)]);
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.dispatch(&mut pass, &self.st_apply, &self.bg_apply_state, self.groups);
            self.dispatch(&mut pass, &self.st_cg_init, &self.bg_cg_init, self.groups);
            self.dispatch(&mut pass, &self.st_reduce[0], &self.bg_reduce[0], 1);
            self.dispatch(&mut pass, &self.st_reduce[1], &self.bg_reduce[1], 1);
        }
        let s = self.read_scalars(Some(enc), S_RECORD)?;
        let bb = s[S_BB];
        let mut report = SolveReport::default();
        if bb > 0.0 {
            let mut it = 0;
            let mut res = 1.0;
            while it < max_iter {
                let k = CHECK_EVERY.min(max_iter - it);
                let mut enc = self.ctx.device.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    for _ in 0..k {
                        self.dispatch(&mut pass, &self.st_apply, &self.bg_apply_p, self.groups);
                        self.dispatch(&mut pass, &self.st_cg_ap, &self.bg_cg_ap, self.groups);
                        self.dispatch(&mut pass, &self.st_reduce[2], &self.bg_reduce[2], 1);
                        self.dispatch(&mut pass, &self.st_cg_step, &self.bg_cg_step, self.groups);
                        self.dispatch(&mut pass, &self.st_reduce[3], &self.bg_reduce[3], 1);
                        self.dispatch(&mut pass, &self.st_reduce[4], &self.bg_reduce[4], 1);
                        self.dispatch(&mut pass, &self.st_cg_dir, &self.bg_cg_dir, self.groups);
                    }
                }
                it += k;
                let s = self.read_scalars(Some(enc), S_RECORD)?;
                res = (s[S_RR] / bb).sqrt();
                if res <= tol || !res.is_finite() {
                    break;
                }
            }
            report.iterations = it;
            report.residual = res;
            SolveReport::check(it, res, tol)?;
        }
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        let sink = if self.has_sink {
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.dispatch(&mut pass, &self.st_sink, &self.bg_sink, self.groups);
            }
            // One record: the counter is reset so that it lands at S_RECORD.
            self.ctx.queue.write_buffer(&self.b_counter, 0, &[0u8; 4]);
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                self.dispatch(&mut pass, &self.st_reduce[5], &self.bg_reduce[5], 1);
            }
            let s = self.read_scalars(Some(enc), S_RECORD + 1)?;
            enc = self.ctx.device.create_command_encoder(&Default::default());
            s[S_RECORD]
        } else {
            0.0
        };
        report.heat_in = dt * (self.power_sum - sink);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.dispatch(&mut pass, &self.st_increment, &self.bg_increment, self.groups);
        }
        self.read_scalars(Some(enc), 0)?;
        Ok(report)
    }

    fn temperature(&self) -> Vec<f64> {
        self.state().into_iter().map(|th| self.t_ref + th).collect()
    }

    fn set_temperature(&mut self, t: &[f64]) {
        let theta: Vec<f64> = t.iter().map(|&x| x - self.t_ref).collect();
        let (hi, lo) = to_fixed(&theta);
        let th: Vec<R> = theta.iter().map(|&x| R::from_f64(x)).collect();
        self.ctx.queue.write_buffer(&self.b_hi, 0, bytemuck::cast_slice(&hi));
        self.ctx.queue.write_buffer(&self.b_lo, 0, bytemuck::cast_slice(&lo));
        self.ctx.queue.write_buffer(&self.b_th, 0, bytemuck::cast_slice(&th));
    }

    fn gather(&self, indices: &[u32]) -> Vec<f64> {
        self.gather_fixed(indices)
    }

    fn thermal_energy(&self) -> f64 {
        self.state().iter().enumerate().map(|(i, th)| self.capacity[i] * (th - (self.initial[i] - self.t_ref))).sum()
    }

    fn memory_bytes(&self) -> usize {
        self.bytes
    }

    fn raw_state(&self) -> (String, Vec<u8>) {
        let n = self.n as u64;
        let rs = std::mem::size_of::<R>() as u64;
        let dev = &self.ctx.device;
        let read = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("raw_state"),
            size: (8 + rs) * n,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&self.b_hi, 0, &read, 0, 4 * n);
        enc.copy_buffer_to_buffer(&self.b_lo, 0, &read, 4 * n, 4 * n);
        enc.copy_buffer_to_buffer(&self.b_th, 0, &read, 8 * n, rs * n);
        self.ctx.queue.submit([enc.finish()]);
        (format!("gpu-{}-fixed48", R::PRECISION), self.map_read(&read, (8 + rs) * n))
    }

    fn set_raw_state(&mut self, layout: &str, bytes: &[u8]) -> bool {
        let n = self.n;
        let rs = std::mem::size_of::<R>();
        if layout != format!("gpu-{}-fixed48", R::PRECISION) || bytes.len() != (8 + rs) * n {
            return false;
        }
        self.ctx.queue.write_buffer(&self.b_hi, 0, &bytes[..4 * n]);
        self.ctx.queue.write_buffer(&self.b_lo, 0, &bytes[4 * n..8 * n]);
        self.ctx.queue.write_buffer(&self.b_th, 0, &bytes[8 * n..]);
        true
    }
}
