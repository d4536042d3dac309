//! Device buffers by name, their allocation against the adapter's limits,
//! the read-back path (every device→host byte is counted here), and the
//! fixed-point state's host conversions.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

use super::context::{unavailable, GpuContext};
use crate::error::Result;

/// Units of the fixed-point state: 2⁻⁴⁸ K (see `shaders/common.wgsl`).
pub(crate) const FIXED_UNIT: f64 = 1.0 / (1u64 << 48) as f64;

/// θ [K] to the fixed-point value of the device state (rounded to its unit).
pub(crate) fn fixed(theta: f64) -> i64 {
    (theta / FIXED_UNIT).round() as i64
}

/// θ \[K\] to the fixed-point (hi, lo) pairs of the device state.
pub(crate) fn to_fixed(theta: &[f64]) -> (Vec<i32>, Vec<u32>) {
    theta
        .iter()
        .map(|&t| {
            let q = fixed(t);
            ((q >> 32) as i32, q as u32)
        })
        .unzip()
}

/// A fixed-point (hi, lo) pair to θ \[K\].
pub(crate) fn from_fixed(hi: i32, lo: u32) -> f64 {
    (((hi as i64) << 32) | lo as i64) as f64 * FIXED_UNIT
}

/// A 96-bit two's-complement sum (three u32 words, lowest first) as an integer.
pub(crate) fn wide_value(w: &[u32]) -> i128 {
    ((w[2] as i32 as i128) << 64) | ((w[1] as i128) << 32) | w[0] as i128
}

/// Storage usage of every state and operator buffer.
pub(crate) const STORAGE: wgpu::BufferUsages =
    wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_DST).union(wgpu::BufferUsages::COPY_SRC);

/// The named buffers of a domain, with the bytes they take.
pub(crate) struct Buffers {
    map: HashMap<&'static str, wgpu::Buffer>,
    /// Bytes allocated.
    pub(crate) bytes: usize,
}

impl Buffers {
    pub(crate) fn new() -> Self {
        Buffers { map: HashMap::new(), bytes: 0 }
    }

    /// Allocates `name` holding `data` (a 4-byte placeholder when empty),
    /// refused when it exceeds the adapter's storage binding size.
    pub(crate) fn add(
        &mut self,
        ctx: &GpuContext,
        name: &'static str,
        data: &[u8],
        usage: wgpu::BufferUsages,
    ) -> Result<()> {
        let buf = self.create(ctx, name, data, usage)?;
        self.map.insert(name, buf);
        Ok(())
    }

    /// A buffer like [`Buffers::add`]'s that the caller keeps.
    pub(crate) fn create(
        &mut self,
        ctx: &GpuContext,
        name: &'static str,
        data: &[u8],
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer> {
        let size = data.len().max(4) as u64;
        let max_binding = ctx.limits.max_storage_buffer_binding_size;
        if size > max_binding {
            return Err(unavailable(format!(
                "`{name}` needs {size} bytes, above the adapter's {max_binding} per storage binding"
            )));
        }
        self.bytes += size as usize;
        let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(name),
            size: size.div_ceil(4) * 4,
            usage,
            mapped_at_creation: false,
        });
        if !data.is_empty() {
            ctx.queue.write_buffer(&buf, 0, data);
        }
        Ok(buf)
    }

    /// A host-readable staging buffer of `size` bytes.
    pub(crate) fn staging(&mut self, ctx: &GpuContext, name: &'static str, size: u64) -> wgpu::Buffer {
        self.bytes += size as usize;
        ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(name),
            size: size.max(4).div_ceil(4) * 4,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The buffer called `name`.
    pub(crate) fn get(&self, name: &str) -> &wgpu::Buffer {
        self.map.get(name).unwrap_or_else(|| panic!("no device buffer `{name}`"))
    }

    /// A resolver for [`super::kernels::Kernel::bind`]: each variable gets
    /// the buffer of its name, except those `subst` maps to another buffer.
    pub(crate) fn with<'a>(&'a self, subst: &'a [(&str, &'a wgpu::Buffer)]) -> impl Fn(&str) -> &'a wgpu::Buffer + 'a {
        move |var| subst.iter().find(|(v, _)| *v == var).map(|(_, b)| *b).unwrap_or_else(|| self.get(var))
    }
}

/// Maps a staging buffer's first `size` bytes and copies them out, counting
/// them in `counter` (the backend's device→host traffic).
pub(crate) fn map_read(ctx: &GpuContext, counter: &AtomicU64, buf: &wgpu::Buffer, size: u64) -> Vec<u8> {
    let slice = buf.slice(0..size);
    slice.map_async(wgpu::MapMode::Read, |r| r.expect("mapping a staging buffer"));
    ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("device poll");
    let data = slice.get_mapped_range().expect("mapped range").to_vec();
    buf.unmap();
    counter.fetch_add(size, Ordering::Relaxed);
    data
}
