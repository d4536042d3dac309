//! Snapshots: a domain's whole state in HDF5, for restarts (format in
//! `docs/snapshot.md`).
//!
//! A snapshot holds the scene's text, the particles, the backend's own state
//! representation (so that a restart on the same backend and precision
//! continues bit for bit) and the temperature in f64 (so that it restores on
//! any backend), the clock, the energy account, the step policy and the
//! current loads of every surface element, and the coupled interfaces
//! registered through the service; a checksum covers all of it.
//! Writes go to a temporary file that is flushed, synced and renamed over
//! the old one: a process killed while writing leaves the previous
//! snapshot intact.
//!
//! The file is sealed: its first 512 bytes are an HDF5 user block
//! holding a magic, the file's length and an FNV-1a hash of everything after
//! the block. A reader checks the seal before HDF5 parses a byte, so that a
//! truncated or corrupted file is refused by Calor instead of reaching the
//! HDF5 library's parser (whose reading of damaged files can crash the
//! process). Files of formats 1 and 2, written before the seal, are refused
//! for the same reason.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::VarLenUnicode;

use crate::coupling::{Acceleration, Exchange, InterfaceSpec, Window};
use crate::domain::{Clock, Domain};
use crate::error::{CalorError, Result};
use crate::model::enclosure::ViewFactors;
use crate::model::{ElementLoad, Irradiated};
use crate::scene::{BackendKind, Precision, Scene, TimeStep};

/// Version of the snapshot layout; a reader refuses other versions.
/// Version 2 added the `interfaces` group, version 3 the seal.
pub(crate) const FORMAT_VERSION: u32 = 3;

/// The kind of an element of `irradiated` that is not irradiated.
const NOT_IRRADIATED: u8 = 255;

/// An element load as stored: kind (0 none, 1 flux, 2 Robin, 3 held) and two values.
fn encode(l: ElementLoad) -> (u8, f64, f64) {
    match l {
        ElementLoad::None => (0, 0.0, 0.0),
        ElementLoad::Flux(q) => (1, q, 0.0),
        ElementLoad::Robin(h, t) => (2, h, t),
        ElementLoad::Held(t) => (3, t, 0.0),
    }
}

/// The element load [`encode`] stored.
fn decode(kind: u8, a: f64, b: f64) -> ElementLoad {
    match kind {
        1 => ElementLoad::Flux(a),
        2 => ElementLoad::Robin(a, b),
        3 => ElementLoad::Held(a),
        _ => ElementLoad::None,
    }
}

/// Size of the user block that carries the seal \[bytes\] (HDF5 wants a
/// power of two ≥ 512).
const SEAL_BYTES: u64 = 512;
/// First bytes of a sealed snapshot.
const SEAL_MAGIC: &[u8; 8] = b"CALORSN\x01";

/// The seal of a file whose HDF5 part starts at [`SEAL_BYTES`]: (length, hash).
fn seal_of(path: &Path) -> std::io::Result<(u64, u64)> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(path)?;
    let len = f.metadata()?.len();
    f.seek(SeekFrom::Start(SEAL_BYTES))?;
    let mut h = Fnv::default();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok((len, h.finish()))
}

/// Writes the seal into the user block of a closed, sealed-layout file.
fn seal(path: &Path) -> std::io::Result<()> {
    use std::io::{Seek, SeekFrom, Write};
    let (len, hash) = seal_of(path)?;
    let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
    f.seek(SeekFrom::Start(0))?;
    let mut block = Vec::with_capacity(24);
    block.extend_from_slice(SEAL_MAGIC);
    block.extend_from_slice(&len.to_le_bytes());
    block.extend_from_slice(&hash.to_le_bytes());
    f.write_all(&block)
}

/// Checks the seal: the magic, the length and the hash.
fn check_seal(path: &Path) -> std::result::Result<(), String> {
    use std::io::Read;
    let mut head = [0u8; 24];
    let mut f = std::fs::File::open(path).map_err(|e| format!("cannot be opened ({e})"))?;
    if f.read_exact(&mut head).is_err() {
        return Err("shorter than any snapshot".into());
    }
    if &head[..8] != SEAL_MAGIC {
        return Err(if head.starts_with(b"\x89HDF\r\n\x1a\n") {
            "an HDF5 file without Calor's seal (a snapshot of format 1 or 2, or another program's file): \
             refused before the HDF5 library parses it"
                .into()
        } else {
            "not a Calor snapshot".into()
        });
    }
    let (len, hash) = seal_of(path).map_err(|e| format!("cannot be read ({e})"))?;
    let stored_len = u64::from_le_bytes(head[8..16].try_into().unwrap_or_default());
    let stored = u64::from_le_bytes(head[16..24].try_into().unwrap_or_default());
    if stored_len != len {
        return Err(format!("{len} bytes, the seal says {stored_len}: truncated or extended"));
    }
    if stored != hash {
        return Err(format!("file hash {hash:016x}, the seal says {stored:016x}: the file is corrupted"));
    }
    Ok(())
}

/// FNV-1a, 64 bit (Fowler, Noll & Vo; offset basis 0xcbf29ce484222325, prime 0x100000001b3).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    /// Adds bytes.
    pub(crate) fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash.
    pub(crate) fn finish(self) -> u64 {
        self.0
    }
}

/// Everything a snapshot holds (besides the particles, rebuilt from the scene).
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The scene text.
    pub scene: String,
    /// Folder the scene's relative paths resolve against.
    pub base_dir: PathBuf,
    /// Backend and precision it was taken on.
    pub backend: String,
    /// Precision it was taken on.
    pub precision: String,
    /// The domain's clock and counters since t = 0 (RKL2 stages are absent
    /// from files without RKL2 steps: 0).
    pub clock: Clock,
    /// The step in force: NaN for `auto`, else seconds.
    pub time_step: f64,
    /// Particle count.
    pub particles: usize,
    /// Temperatures \[K\].
    pub temperature: Vec<f64>,
    /// The backend's state layout and bytes.
    pub raw_layout: String,
    /// The backend's state bytes.
    pub raw: Vec<u8>,
    /// Element loads: kind (0 none, 1 flux, 2 Robin, 3 held) and two values.
    pub loads: Vec<(u8, f64, f64)>,
    /// The elements of coupled walls with an emissivity, wall by wall: the
    /// convective part of what each was last sent with an irradiation (kind
    /// and two values as `loads`; kind 255: not irradiated) and its G
    /// [W/m²] (empty for a scene without such walls).
    pub irradiated: Vec<(u8, f64, f64, f64)>,
    /// The enclosures' view factors, one per `[[enclosure]]` (a restore
    /// takes them instead of casting rays again).
    pub(crate) enclosures: Vec<ViewFactors>,
    /// The enclosures' patches' irradiations G [W/m²], every patch in order.
    pub(crate) irradiations: Vec<f64>,
    /// The coupled interfaces registered on the domain (the service's); their
    /// maps are rebuilt from these on restore (the build is deterministic).
    pub interfaces: Vec<InterfaceSpec>,
    /// The open sub-cycling window of a coupled domain: heat sent that the
    /// solid has not taken yet.
    pub window: Option<Window>,
}

impl Snapshot {
    /// Captures a domain.
    pub fn of(d: &Domain) -> Snapshot {
        let (raw_layout, raw) = d.raw_state();
        let (b, p) = d.backend_info();
        Snapshot {
            scene: d.scene().text.clone(),
            base_dir: d.scene().base_dir.clone(),
            backend: b.to_string(),
            precision: p.to_string(),
            clock: d.clock(),
            time_step: match d.stepper().requested {
                TimeStep::Auto => f64::NAN,
                TimeStep::Fixed(s) => s,
            },
            particles: d.geometry().len(),
            temperature: d.temperature(),
            raw_layout,
            raw,
            loads: d.model().loads.iter().map(|&l| encode(l)).collect(),
            enclosures: d.model().radiation.enclosures.iter().map(|e| e.view.clone()).collect(),
            irradiations: d.model().radiation.irradiations(),
            irradiated: d
                .model()
                .radiation
                .irradiated()
                .into_iter()
                .map(|i| match i {
                    Some(i) => {
                        let (k, a, b) = encode(i.convective);
                        (k, a, b, i.irradiation)
                    }
                    None => (NOT_IRRADIATED, 0.0, 0.0, 0.0),
                })
                .collect(),
            interfaces: Vec::new(),
            window: None,
        }
    }

    fn checksum(&self) -> u64 {
        let mut h = Fnv::default();
        h.update(self.scene.as_bytes());
        h.update(self.backend.as_bytes());
        h.update(self.precision.as_bytes());
        for v in [self.clock.time, self.clock.heat_in, self.time_step] {
            h.update(&v.to_bits().to_le_bytes());
        }
        h.update(&self.clock.steps.to_le_bytes());
        h.update(&self.clock.cg_iterations.to_le_bytes());
        // Only RKL2 runs record stages: files without them keep their checksum.
        if self.clock.stages > 0 {
            h.update(&self.clock.stages.to_le_bytes());
        }
        h.update(&(self.particles as u64).to_le_bytes());
        h.update(bytemuck::cast_slice(&self.temperature));
        h.update(self.raw_layout.as_bytes());
        h.update(&self.raw);
        for (k, a, b) in &self.loads {
            h.update(&[*k]);
            h.update(&a.to_bits().to_le_bytes());
            h.update(&b.to_bits().to_le_bytes());
        }
        // Only scenes with enclosures record them: other files keep their checksum.
        for v in &self.enclosures {
            for x in v.area.iter().chain(&v.value).chain(&v.outside) {
                h.update(&x.to_bits().to_le_bytes());
            }
            for &p in &v.ptr {
                h.update(&(p as u64).to_le_bytes());
            }
            h.update(bytemuck::cast_slice(&v.col));
        }
        for g in &self.irradiations {
            h.update(&g.to_bits().to_le_bytes());
        }
        // Only scenes with irradiated walls record them: other files keep their checksum.
        for (k, a, b, g) in &self.irradiated {
            h.update(&[*k]);
            for v in [a, b, g] {
                h.update(&v.to_bits().to_le_bytes());
            }
        }
        for i in &self.interfaces {
            h.update(i.boundary.as_bytes());
            h.update(&i.tolerance.unwrap_or(f64::NAN).to_bits().to_le_bytes());
            h.update(&[i.allow_unmatched as u8]);
            for c in &i.centres {
                h.update(bytemuck::cast_slice(&c.to_array()));
            }
            h.update(bytemuck::cast_slice(&i.areas));
            // Only partitioned interfaces record parts: other files keep their checksum.
            if i.parts.len() > 1 {
                for &n in &i.parts {
                    h.update(&(n as u64).to_le_bytes());
                }
            }
            // Likewise only accelerated ones their acceleration.
            if let Some(a) = &i.acceleration {
                h.update(bytemuck::cast_slice(&a.to_values()));
            }
            if let Some(e) = &i.exchange {
                h.update(b"exchange");
                h.update(bytemuck::cast_slice(&e.to_values()));
            }
        }
        // And only sub-cycled domains their window.
        if let Some(w) = &self.window {
            h.update(&w.solid_dt.to_bits().to_le_bytes());
            h.update(&w.elapsed.to_bits().to_le_bytes());
            for map in [&w.heat, &w.start_walls, &w.end_walls] {
                for (name, v) in map {
                    h.update(name.as_bytes());
                    h.update(bytemuck::cast_slice(v));
                }
            }
        }
        h.finish()
    }

    /// Writes to `path` crash-safely: a temporary file beside it, flushed,
    /// synced, then renamed over `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let tmp = path.with_extension(format!("h5.tmp-{}", std::process::id()));
        let r = self.write_file(&tmp).and_then(|_| {
            seal(&tmp).map_err(|source| CalorError::Io { path: tmp.clone(), source })?;
            std::fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|source| CalorError::Io { path: tmp.clone(), source })?;
            std::fs::rename(&tmp, path).map_err(|source| CalorError::Io { path: path.to_path_buf(), source })?;
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                // The rename is durable once the folder is synced.
                if let Ok(f) = std::fs::File::open(dir) {
                    let _ = f.sync_all();
                }
            }
            Ok(())
        });
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        r?;
        let xdmf = path.with_extension("xdmf");
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        std::fs::write(
            &xdmf,
            crate::output::xdmf_fields(&name, self.particles, &[(self.clock.time, "state/temperature")]),
        )
        .map_err(|source| CalorError::Io { path: xdmf, source })
    }

    fn write_file(&self, path: &Path) -> Result<()> {
        let h = |source| CalorError::Hdf5 { path: path.to_path_buf(), source };
        let f = hdf5::File::with_options()
            .with_fapl(|p| p.fclose_degree(hdf5::file::FileCloseDegree::Strong).file_locking(false))
            .with_fcpl(|p| p.userblock(SEAL_BYTES))
            .create(path)
            .map_err(h)?;
        let w = || -> hdf5::Result<()> {
            let s = |name: &str, v: &str| -> hdf5::Result<()> {
                let v = VarLenUnicode::from_str(v).map_err(|e| hdf5::Error::from(e.to_string().as_str()))?;
                f.new_attr::<VarLenUnicode>().shape(()).create(name)?.write_scalar(&v)
            };
            f.new_attr::<u32>().shape(()).create("format_version")?.write_scalar(&FORMAT_VERSION)?;
            s("code_version", crate::VERSION)?;
            s("scene", &self.scene)?;
            s("base_dir", &self.base_dir.to_string_lossy())?;
            s("backend", &self.backend)?;
            s("precision", &self.precision)?;
            s("raw_layout", &self.raw_layout)?;
            f.new_attr::<f64>().shape(()).create("time")?.write_scalar(&self.clock.time)?;
            f.new_attr::<u64>().shape(()).create("steps")?.write_scalar(&self.clock.steps)?;
            f.new_attr::<f64>().shape(()).create("heat_in")?.write_scalar(&self.clock.heat_in)?;
            f.new_attr::<u64>().shape(()).create("cg_iterations")?.write_scalar(&self.clock.cg_iterations)?;
            if self.clock.stages > 0 {
                f.new_attr::<u64>().shape(()).create("rkl2_stages")?.write_scalar(&self.clock.stages)?;
            }
            f.new_attr::<f64>().shape(()).create("time_step")?.write_scalar(&self.time_step)?;
            f.new_attr::<u64>().shape(()).create("particle_count")?.write_scalar(&(self.particles as u64))?;
            let st = f.create_group("state")?;
            st.new_dataset::<f64>().shape(self.particles).create("temperature")?.write_raw(&self.temperature)?;
            st.new_dataset::<u8>().shape(self.raw.len()).create("raw")?.write_raw(&self.raw)?;
            let lg = f.create_group("loads")?;
            let k: Vec<u8> = self.loads.iter().map(|l| l.0).collect();
            let a: Vec<f64> = self.loads.iter().map(|l| l.1).collect();
            let b: Vec<f64> = self.loads.iter().map(|l| l.2).collect();
            lg.new_dataset::<u8>().shape(k.len()).create("kind")?.write_raw(&k)?;
            lg.new_dataset::<f64>().shape(a.len()).create("a")?.write_raw(&a)?;
            lg.new_dataset::<f64>().shape(b.len()).create("b")?.write_raw(&b)?;
            if !self.enclosures.is_empty() {
                let eg = f.create_group("enclosures")?;
                for (k, v) in self.enclosures.iter().enumerate() {
                    let g = eg.create_group(&format!("{k}"))?;
                    g.new_dataset::<f64>().shape(v.area.len()).create("area")?.write_raw(&v.area)?;
                    let ptr: Vec<u64> = v.ptr.iter().map(|&p| p as u64).collect();
                    g.new_dataset::<u64>().shape(ptr.len()).create("ptr")?.write_raw(&ptr)?;
                    g.new_dataset::<u32>().shape(v.col.len()).create("col")?.write_raw(&v.col)?;
                    g.new_dataset::<f64>().shape(v.value.len()).create("value")?.write_raw(&v.value)?;
                    g.new_dataset::<f64>().shape(v.outside.len()).create("outside")?.write_raw(&v.outside)?;
                }
                let g = &self.irradiations;
                eg.new_dataset::<f64>().shape(g.len()).create("irradiation")?.write_raw(g)?;
            }
            if !self.irradiated.is_empty() {
                let rg = f.create_group("irradiated")?;
                let i = &self.irradiated;
                let k: Vec<u8> = i.iter().map(|l| l.0).collect();
                rg.new_dataset::<u8>().shape(k.len()).create("kind")?.write_raw(&k)?;
                for (name, column) in [("a", 1), ("b", 2), ("irradiation", 3)] {
                    let v: Vec<f64> = i.iter().map(|l| [l.1, l.2, l.3][column - 1]).collect();
                    rg.new_dataset::<f64>().shape(v.len()).create(name)?.write_raw(&v)?;
                }
            }
            let ig = f.create_group("interfaces")?;
            for (k, i) in self.interfaces.iter().enumerate() {
                let g = ig.create_group(&format!("{k}"))?;
                let v = VarLenUnicode::from_str(&i.boundary).map_err(|e| hdf5::Error::from(e.to_string().as_str()))?;
                g.new_attr::<VarLenUnicode>().shape(()).create("boundary")?.write_scalar(&v)?;
                g.new_attr::<f64>().shape(()).create("tolerance")?.write_scalar(&i.tolerance.unwrap_or(f64::NAN))?;
                g.new_attr::<u8>().shape(()).create("allow_unmatched")?.write_scalar(&(i.allow_unmatched as u8))?;
                let c: Vec<f64> = i.centres.iter().flat_map(|c| c.to_array()).collect();
                g.new_dataset::<f64>().shape([i.centres.len(), 3]).create("centres")?.write_raw(&c)?;
                g.new_dataset::<f64>().shape(i.areas.len()).create("areas")?.write_raw(&i.areas)?;
                if i.parts.len() > 1 {
                    let parts: Vec<u64> = i.parts.iter().map(|&n| n as u64).collect();
                    g.new_dataset::<u64>().shape(parts.len()).create("parts")?.write_raw(&parts)?;
                }
                if let Some(a) = &i.acceleration {
                    g.new_dataset::<f64>().shape(7).create("acceleration")?.write_raw(&a.to_values())?;
                }
                if let Some(e) = &i.exchange {
                    g.new_dataset::<f64>().shape(1).create("exchange")?.write_raw(&e.to_values())?;
                }
            }
            if let Some(w) = &self.window {
                let wg = f.create_group("window")?;
                wg.new_attr::<f64>().shape(()).create("solid_dt")?.write_scalar(&w.solid_dt)?;
                wg.new_attr::<f64>().shape(()).create("elapsed")?.write_scalar(&w.elapsed)?;
                for (part, map) in [("heat", &w.heat), ("start_walls", &w.start_walls), ("end_walls", &w.end_walls)] {
                    let pg = wg.create_group(part)?;
                    for (name, v) in map {
                        pg.new_dataset::<f64>().shape(v.len()).create(name.as_str())?.write_raw(v)?;
                    }
                }
            }
            f.new_attr::<u64>().shape(()).create("checksum")?.write_scalar(&self.checksum())?;
            Ok(())
        };
        w().map_err(h)?;
        f.close().map_err(h)
    }

    /// Reads and checks a snapshot: a truncated, corrupted or incompatible
    /// file is refused with the reason.
    pub fn read(path: &Path) -> Result<Snapshot> {
        Self::read_within(path, crate::domain::Budget::UNLIMITED)
    }

    /// [`Snapshot::read`] within a budget: the particle count (at most
    /// [`crate::scene::MAX_PARTICLES`] and the budget's) and every dataset's
    /// size are checked before any array is read, so that a file declaring a
    /// huge (sparse) dataset costs nothing. The seal is checked first: an
    /// unsealed, damaged or foreign file never reaches HDF5.
    pub(crate) fn read_within(path: &Path, budget: crate::domain::Budget) -> Result<Snapshot> {
        let bad = |reason: String| CalorError::Snapshot { path: path.to_path_buf(), reason };
        check_seal(path).map_err(bad)?;
        // No file lock (see `output::ResultWriter::create`): readers and writers
        // of a snapshot never share a file name while it is written.
        let f = hdf5::File::with_options()
            .with_fapl(|p| p.file_locking(false))
            .open(path)
            .map_err(|e| bad(format!("not a readable HDF5 file ({e})")))?;
        let r = || -> hdf5::Result<Result<Snapshot>> {
            let s = |name: &str| -> hdf5::Result<String> {
                Ok(f.attr(name)?.read_scalar::<VarLenUnicode>()?.as_str().to_string())
            };
            let version: u32 = f.attr("format_version")?.read_scalar()?;
            if version != FORMAT_VERSION {
                return Err(hdf5::Error::from(
                    format!("format_version {version}, this build reads {FORMAT_VERSION}").as_str(),
                ));
            }
            let st = f.group("state")?;
            let lg = f.group("loads")?;
            let n: u64 = f.attr("particle_count")?.read_scalar()?;
            if n as f64 > crate::scene::MAX_PARTICLES {
                return Err(hdf5::Error::from(
                    format!("particle_count {n} is above the scene limit of {:.0e}", crate::scene::MAX_PARTICLES)
                        .as_str(),
                ));
            }
            if let Err(e) = budget.check(n, 0) {
                return Ok(Err(e));
            }
            // Per particle at most: one temperature, 2 × 8 raw state bytes,
            // and (a particle has at most 6 faces) 6 surface elements, each
            // with one load and, in interfaces, 3 + 1 values.
            let sized = |d: hdf5::Dataset, most: u64| -> hdf5::Result<hdf5::Dataset> {
                let size = d.size() as u64;
                if size > most {
                    return Err(hdf5::Error::from(
                        format!("dataset `{}` holds {size} values, more than {most} for {n} particles", d.name())
                            .as_str(),
                    ));
                }
                Ok(d)
            };
            let elements = 6 * n;
            let kinds: Vec<u8> = sized(lg.dataset("kind")?, elements)?.read_raw()?;
            let a: Vec<f64> = sized(lg.dataset("a")?, elements)?.read_raw()?;
            let b: Vec<f64> = sized(lg.dataset("b")?, elements)?.read_raw()?;
            let mut interfaces = Vec::new();
            if version >= 2 {
                let ig = f.group("interfaces")?;
                for k in 0..ig.len() as usize {
                    let g = ig.group(&format!("{k}"))?;
                    let c: Vec<f64> = sized(g.dataset("centres")?, 3 * elements)?.read_raw()?;
                    let tol: f64 = g.attr("tolerance")?.read_scalar()?;
                    interfaces.push(InterfaceSpec {
                        boundary: g.attr("boundary")?.read_scalar::<VarLenUnicode>()?.as_str().to_string(),
                        centres: c.chunks_exact(3).map(|p| glam::DVec3::new(p[0], p[1], p[2])).collect(),
                        areas: sized(g.dataset("areas")?, elements)?.read_raw()?,
                        tolerance: if tol.is_nan() { None } else { Some(tol) },
                        allow_unmatched: g.attr("allow_unmatched")?.read_scalar::<u8>()? != 0,
                        parts: if g.link_exists("parts") {
                            let p: Vec<u64> = sized(g.dataset("parts")?, elements)?.read_raw()?;
                            p.into_iter().map(|n| n as usize).collect()
                        } else {
                            Vec::new()
                        },
                        acceleration: if g.link_exists("acceleration") {
                            let v: Vec<f64> = sized(g.dataset("acceleration")?, 7)?.read_raw()?;
                            match Acceleration::from_values(&v) {
                                Ok(a) => Some(a),
                                Err(e) => return Ok(Err(bad(format!("interfaces/{k}/acceleration: {e}")))),
                            }
                        } else {
                            None
                        },
                        exchange: if g.link_exists("exchange") {
                            let v: Vec<f64> = sized(g.dataset("exchange")?, 1)?.read_raw()?;
                            match Exchange::from_values(&v) {
                                Ok(e) => Some(e),
                                Err(e) => return Ok(Err(bad(format!("interfaces/{k}/exchange: {e}")))),
                            }
                        } else {
                            None
                        },
                    });
                }
            }
            let irradiated = if f.link_exists("irradiated") {
                let rg = f.group("irradiated")?;
                let kinds: Vec<u8> = sized(rg.dataset("kind")?, elements)?.read_raw()?;
                let col = |name: &str| -> hdf5::Result<Vec<f64>> { sized(rg.dataset(name)?, elements)?.read_raw() };
                let (a, b, g) = (col("a")?, col("b")?, col("irradiation")?);
                if a.len() != kinds.len() || b.len() != kinds.len() || g.len() != kinds.len() {
                    return Ok(Err(bad("irradiated: its datasets differ in length".to_string())));
                }
                (0..kinds.len()).map(|i| (kinds[i], a[i], b[i], g[i])).collect()
            } else {
                Vec::new()
            };
            let (mut enclosures, mut irradiations) = (Vec::new(), Vec::new());
            if f.link_exists("enclosures") {
                let eg = f.group("enclosures")?;
                irradiations = sized(eg.dataset("irradiation")?, elements)?.read_raw()?;
                for k in 0.. {
                    let Ok(g) = eg.group(&format!("{k}")) else { break };
                    let area: Vec<f64> = sized(g.dataset("area")?, elements)?.read_raw()?;
                    let p = area.len() as u64;
                    let ptr: Vec<u64> = sized(g.dataset("ptr")?, p + 1)?.read_raw()?;
                    // A patch sees at most every patch.
                    let col: Vec<u32> = sized(g.dataset("col")?, p * p)?.read_raw()?;
                    let value: Vec<f64> = sized(g.dataset("value")?, p * p)?.read_raw()?;
                    let outside: Vec<f64> = sized(g.dataset("outside")?, p)?.read_raw()?;
                    let ptr: Vec<usize> = ptr.into_iter().map(|x| x as usize).collect();
                    let consistent = ptr.len() == area.len() + 1
                        && outside.len() == area.len()
                        && col.len() == value.len()
                        && ptr.first() == Some(&0)
                        && ptr.last() == Some(&col.len())
                        && ptr.windows(2).all(|w| w[0] <= w[1])
                        && col.iter().all(|&c| (c as usize) < area.len());
                    if !consistent {
                        return Ok(Err(bad(format!("enclosures/{k}: its view factors are inconsistent"))));
                    }
                    enclosures.push(ViewFactors { area, ptr, col, value, outside });
                }
            }
            let window = if f.link_exists("window") {
                let wg = f.group("window")?;
                let read = |part: &str| -> hdf5::Result<BTreeMap<String, Vec<f64>>> {
                    let pg = wg.group(part)?;
                    let mut out = BTreeMap::new();
                    for name in pg.member_names()? {
                        out.insert(name.clone(), sized(pg.dataset(&name)?, elements)?.read_raw()?);
                    }
                    Ok(out)
                };
                Some(Window {
                    solid_dt: wg.attr("solid_dt")?.read_scalar()?,
                    elapsed: wg.attr("elapsed")?.read_scalar()?,
                    heat: read("heat")?,
                    start_walls: read("start_walls")?,
                    end_walls: read("end_walls")?,
                })
            } else {
                None
            };
            Ok(Ok(Snapshot {
                scene: s("scene")?,
                base_dir: PathBuf::from(s("base_dir")?),
                backend: s("backend")?,
                precision: s("precision")?,
                raw_layout: s("raw_layout")?,
                clock: Clock {
                    time: f.attr("time")?.read_scalar()?,
                    steps: f.attr("steps")?.read_scalar()?,
                    heat_in: f.attr("heat_in")?.read_scalar()?,
                    cg_iterations: f.attr("cg_iterations")?.read_scalar()?,
                    stages: if f.attr_names()?.iter().any(|a| a == "rkl2_stages") {
                        f.attr("rkl2_stages")?.read_scalar()?
                    } else {
                        0
                    },
                },
                time_step: f.attr("time_step")?.read_scalar()?,
                particles: n as usize,
                temperature: sized(st.dataset("temperature")?, n)?.read_raw()?,
                raw: sized(st.dataset("raw")?, 16 * n)?.read_raw()?,
                loads: kinds.into_iter().zip(a).zip(b).map(|((k, a), b)| (k, a, b)).collect(),
                irradiated,
                enclosures,
                irradiations,
                interfaces,
                window,
            }))
        };
        let snap = r().map_err(|e| bad(format!("incomplete or incompatible: {e}")))??;
        let stored: u64 =
            f.attr("checksum").and_then(|a| a.read_scalar()).map_err(|e| bad(format!("no checksum: {e}")))?;
        let actual = snap.checksum();
        if stored != actual {
            return Err(bad(format!(
                "checksum mismatch (stored {stored:016x}, contents {actual:016x}): the file is corrupted"
            )));
        }
        if snap.temperature.len() != snap.particles {
            return Err(bad(format!("{} temperatures for {} particles", snap.temperature.len(), snap.particles)));
        }
        Ok(snap)
    }

    /// A new domain continuing from this snapshot; `backend`/`precision`
    /// override the scene's. On the backend and precision it was taken on
    /// the continuation is bit-exact; elsewhere the temperatures carry over.
    pub fn restore(&self, backend: Option<BackendKind>, precision: Option<Precision>) -> Result<Domain> {
        self.restore_within(backend, precision, crate::domain::Budget::UNLIMITED, &Default::default())
    }

    /// [`Snapshot::restore`] within a daemon's budget (checked before the
    /// build), stopped between build phases once `cancel` is set.
    pub(crate) fn restore_within(
        &self,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
        budget: crate::domain::Budget,
        cancel: &crate::backend::Cancel,
    ) -> Result<Domain> {
        let scene = Scene::parse(&self.scene, &self.base_dir)?;
        let views = (!self.enclosures.is_empty()).then(|| self.enclosures.clone());
        let mut d = Domain::build(scene, (backend, precision), budget, cancel, views)?;
        if d.geometry().len() != self.particles || d.model().loads.len() != self.loads.len() {
            return Err(CalorError::Snapshot {
                path: PathBuf::new(),
                reason: format!(
                    "the scene now builds {} particles and {} surface elements, the snapshot holds {} and {}",
                    d.geometry().len(),
                    d.model().loads.len(),
                    self.particles,
                    self.loads.len()
                ),
            });
        }
        let loads: Vec<ElementLoad> = self.loads.iter().map(|&(k, a, b)| decode(k, a, b)).collect();
        let irradiated: Vec<Option<Irradiated>> = self
            .irradiated
            .iter()
            .map(|&(k, a, b, g)| {
                (k != NOT_IRRADIATED).then(|| Irradiated { convective: decode(k, a, b), irradiation: g })
            })
            .collect();
        d.restore_state(
            &loads,
            (&irradiated, &self.irradiations),
            (&self.raw_layout, &self.raw),
            &self.temperature,
            self.clock,
            if self.time_step.is_nan() { TimeStep::Auto } else { TimeStep::Fixed(self.time_step) },
        )?;
        Ok(d)
    }
}
