//! The adapter and its device, one per process.

use crate::error::{CalorError, Result};

/// An adapter and its device.
#[derive(Clone)]
pub struct GpuContext {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    /// What the adapter is.
    pub info: wgpu::AdapterInfo,
    /// Whether f64 shaders are available.
    pub f64: bool,
    pub(crate) limits: wgpu::Limits,
}

/// The process's one device (see [`GpuContext::shared`]), or why there is none.
static SHARED: std::sync::OnceLock<std::result::Result<GpuContext, String>> = std::sync::OnceLock::new();

pub(crate) fn unavailable(reason: String) -> CalorError {
    CalorError::BackendUnavailable { backend: "gpu".into(), reason }
}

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
            .map_err(unavailable)
    }

    /// The best adapter of this machine, or why there is none (a new device each call).
    pub fn new() -> Result<GpuContext> {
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
