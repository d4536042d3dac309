//! Result files (docs/scene.md, "Result file"): `result.h5` and the
//! `result.xdmf` sidecar that lets ParaView open the particle fields.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::VarLenUnicode;

use crate::domain::Domain;
use crate::error::{CalorError, Result};

/// An open result file being written.
pub(crate) struct ResultWriter {
    path: PathBuf,
    file: hdf5::File,
    outputs: Vec<f64>,
    n: usize,
}

/// Energy records.
#[derive(Debug, Clone, Default)]
pub(crate) struct Diagnostics {
    /// Times \[s\].
    pub time: Vec<f64>,
    /// Σ m c (T − T_initial) \[J\].
    pub thermal_energy: Vec<f64>,
    /// Heat in since t = 0 \[J\].
    pub heat_in: Vec<f64>,
}

fn string_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    // VarLenUnicode rejects interior NULs; scene text has none after TOML parsing.
    let v = VarLenUnicode::from_str(&value.replace('\0', "")).map_err(|e| hdf5::Error::from(e.to_string().as_str()))?;
    loc.new_attr::<VarLenUnicode>().shape(()).create(name)?.write_scalar(&v)
}

impl ResultWriter {
    /// Creates `dir/result.h5` with the particles and root attributes.
    pub fn create(dir: &Path, domain: &Domain) -> Result<ResultWriter> {
        std::fs::create_dir_all(dir).map_err(|source| CalorError::Io { path: dir.to_path_buf(), source })?;
        let path = dir.join("result.h5");
        let h = |source| CalorError::Hdf5 { path: path.clone(), source };
        // Strong close degree: closing the file closes every object in it, so the
        // file is complete when `finish` returns. No HDF5 file lock: its
        // descriptor has no close-on-exec flag, so a child process started
        // meanwhile (by a host program, or a test) would inherit the lock and
        // keep others from opening the finished file.
        let file = hdf5::File::with_options()
            .with_fapl(|p| p.fclose_degree(hdf5::file::FileCloseDegree::Strong).file_locking(false))
            .create(&path)
            .map_err(h)?;
        let g = &domain.geometry();
        let n = g.len();
        let w = || -> hdf5::Result<()> {
            let p = file.create_group("particles")?;
            let pos: Vec<f64> = g.position.iter().flat_map(|x| x.to_array()).collect();
            p.new_dataset::<f64>().shape((n, 3)).create("position")?.write_raw(&pos)?;
            // V_i = w_i dx³ / 64, the part of the body each particle stands for.
            let units = crate::geometry::VOLUME_UNITS as f64;
            let volume: Vec<f64> =
                domain.model().volume_weight.iter().map(|&w| w as f64 / units * g.volume()).collect();
            p.new_dataset::<f64>().shape(n).create("volume")?.write_raw(&volume)?;
            p.new_dataset::<u32>().shape(n).create("body")?.write_raw(&g.body)?;
            p.new_dataset::<f64>().shape(n).create("initial_temperature")?.write_raw(&domain.model().initial)?;
            file.create_group("output")?;
            let (backend, precision) = domain.backend_info();
            string_attr(&file, "scene", &domain.scene().text)?;
            string_attr(&file, "code_version", crate::VERSION)?;
            string_attr(&file, "backend", backend)?;
            string_attr(&file, "precision", &precision.to_string())?;
            file.new_attr::<u64>().shape(()).create("particle_count")?.write_scalar(&(n as u64))?;
            Ok(())
        };
        w().map_err(h)?;
        Ok(ResultWriter { path, file, outputs: Vec::new(), n })
    }

    fn h5(&self) -> impl Fn(hdf5::Error) -> CalorError + '_ {
        |source| CalorError::Hdf5 { path: self.path.clone(), source }
    }

    /// Writes the field at an output time.
    pub(crate) fn write_output(&mut self, time: f64, temperature: &[f64]) -> Result<()> {
        let name = format!("output/{:06}", self.outputs.len());
        let w = || -> hdf5::Result<()> {
            let g = self.file.create_group(&name)?;
            g.new_attr::<f64>().shape(()).create("time")?.write_scalar(&time)?;
            g.new_dataset::<f64>().shape(self.n).create("temperature")?.write_raw(temperature)?;
            Ok(())
        };
        w().map_err(self.h5())?;
        self.outputs.push(time);
        Ok(())
    }

    /// Writes probes and diagnostics, closes the file and writes the XDMF sidecar.
    pub(crate) fn finish(
        self,
        domain: &Domain,
        probe_times: &[f64],
        probes: &[Vec<Vec<f64>>],
        diag: &Diagnostics,
    ) -> Result<()> {
        let w = || -> hdf5::Result<()> {
            let pg = self.file.create_group("probes")?;
            for (k, p) in domain.probes().iter().enumerate() {
                let g = pg.create_group(&p.name)?;
                let np = p.points.len();
                let pos: Vec<f64> = p.points.iter().flat_map(|x| x.to_array()).collect();
                g.new_dataset::<f64>().shape((np, 3)).create("position")?.write_raw(&pos)?;
                g.new_dataset::<f64>().shape(probe_times.len()).create("time")?.write_raw(probe_times)?;
                let vals: Vec<f64> = probes.iter().flat_map(|at| at[k].iter().copied()).collect();
                g.new_dataset::<f64>().shape((probe_times.len(), np)).create("temperature")?.write_raw(&vals)?;
            }
            let d = self.file.create_group("diagnostics")?;
            let m = diag.time.len();
            d.new_dataset::<f64>().shape(m).create("time")?.write_raw(&diag.time)?;
            d.new_dataset::<f64>().shape(m).create("thermal_energy")?.write_raw(&diag.thermal_energy)?;
            d.new_dataset::<f64>().shape(m).create("heat_in")?.write_raw(&diag.heat_in)?;
            Ok(())
        };
        w().map_err(self.h5())?;
        let dir = self.path.parent().map(Path::to_path_buf).unwrap_or_default();
        let xdmf = xdmf("result.h5", self.n, &self.outputs);
        let xpath = dir.join("result.xdmf");
        std::fs::write(&xpath, xdmf).map_err(|source| CalorError::Io { path: xpath, source })?;
        self.file.close().map_err(|source| CalorError::Hdf5 { path: self.path.clone(), source })?;
        Ok(())
    }
}

/// The XDMF 3 text of a particle result with one grid per output time.
pub fn xdmf(h5_name: &str, n: usize, times: &[f64]) -> String {
    let fields: Vec<(f64, String)> =
        times.iter().enumerate().map(|(k, &t)| (t, format!("output/{k:06}/temperature"))).collect();
    let refs: Vec<(f64, &str)> = fields.iter().map(|(t, p)| (*t, p.as_str())).collect();
    xdmf_fields(h5_name, n, &refs)
}

/// The XDMF 3 text of particle grids, one per (time, temperature dataset path).
pub(crate) fn xdmf_fields(h5_name: &str, n: usize, fields: &[(f64, &str)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
    );
    for (k, (t, field)) in fields.iter().enumerate() {
        s += &format!(
            "   <Grid Name=\"t{k:06}\" GridType=\"Uniform\">\n    <Time Value=\"{t:.17e}\"/>\n\
             \x20   <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\"/>\n\
             \x20   <Geometry GeometryType=\"XYZ\">\n     <DataItem Dimensions=\"{n} 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{h5_name}:/particles/position</DataItem>\n    </Geometry>\n\
             \x20   <Attribute Name=\"temperature\" AttributeType=\"Scalar\" Center=\"Node\">\n     <DataItem Dimensions=\"{n}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{h5_name}:/{field}</DataItem>\n    </Attribute>\n\
             \x20   <Attribute Name=\"body\" AttributeType=\"Scalar\" Center=\"Node\">\n     <DataItem Dimensions=\"{n}\" NumberType=\"UInt\" Precision=\"4\" Format=\"HDF\">{h5_name}:/particles/body</DataItem>\n    </Attribute>\n   </Grid>\n"
        );
    }
    s += "  </Grid>\n </Domain>\n</Xdmf>\n";
    s
}
