//! `calor bench --stl`: what an STL part costs to build, against a box of
//! the same particle count, measured side by side in one run.
//!
//! For each STL file and particle count N the part is built at the spacing
//! that gives it about N particles, dx = (V / N)^(1/3) for its enclosed
//! volume V (then corrected once from the exact count), and so is a cube of
//! N particles. Each build is timed in its three phases: the plan (the STL
//! read and checked, its hierarchy built, the particles counted row by
//! row), the fill (the lattice rows, the surface elements and their
//! samples) and the model (volume weights, ghosts, closures, flux map and
//! conduction rows). The part's surface is larger than the cube's, so the
//! part pays more in the model for its surface as well as for its mesh; the
//! surface cells (area / dx²) of both are reported beside the times.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use calor::error::Result;
use calor::geometry::{BuildCost, Geometry};
use calor::model::Model;
use calor::scene::Scene;

/// One measured build.
#[derive(Debug, Clone, Serialize)]
pub struct StlRow {
    /// The STL file, or `box` for the reference cube.
    pub part: String,
    /// Triangles of the part (12 for the cube, written as a box shape).
    pub triangles: usize,
    /// Particle count asked for.
    pub target: usize,
    /// Particles built.
    pub particles: usize,
    /// Spacing \[m\].
    pub spacing: f64,
    /// Surface cells, area / dx² [-].
    pub surface_cells: u64,
    /// Seconds of the plan: read, check, hierarchy, row count.
    pub plan_seconds: f64,
    /// Seconds of the fill (the plan excluded).
    pub fill_seconds: f64,
    /// Seconds of the model build.
    pub model_seconds: f64,
}

/// The scene of one body of `shape` at spacing `dx`, in f32 on the CPU.
fn scene_text(shape: &str, dx: f64) -> String {
    format!(
        "[numerics]\nspacing = {dx:e}\nbackend = \"cpu\"\n[[material]]\nname = \"steel\"\ndensity = 7850.0\n\
         specific_heat = 460.0\nconductivity = 45.0\n[[body]]\nname = \"part\"\nmaterial = \"steel\"\n\
         initial_temperature = 300.0\nshape = {shape}\n[[boundary]]\nname = \"heated\"\nbody = \"part\"\n\
         faces = [\"{face}\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n[run]\nend_time = 1.0\n",
        face = if shape.contains("stl") { "surface" } else { "x-" }
    )
}

/// Builds `shape` at about `target` particles and times its phases.
fn time_build(part: &str, shape: &str, target: usize, dir: &Path) -> Result<StlRow> {
    // The spacing from a coarse count, then corrected once from the exact one.
    let count =
        |dx: f64| -> Result<u64> { Ok(BuildCost::of(&Scene::parse(&scene_text(shape, dx), dir)?.setup())?.particles) };
    let mut dx = 0.05;
    for _ in 0..2 {
        let n = count(dx)?.max(1) as f64;
        dx *= (n / target as f64).cbrt();
    }
    let scene = Scene::parse(&scene_text(shape, dx), dir)?;
    let setup = scene.setup();
    let t = Instant::now();
    let cost = BuildCost::of(&setup)?;
    let plan_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let geometry = Geometry::build(&setup)?;
    let fill_seconds = (t.elapsed().as_secs_f64() - plan_seconds).max(0.0);
    let t = Instant::now();
    let model = Model::build(&setup, &geometry)?;
    let model_seconds = t.elapsed().as_secs_f64();
    drop(model);
    let triangles = match &geometry.shapes[0] {
        calor::geometry::Shape::Mesh(m) => m.triangles(),
        _ => 12,
    };
    Ok(StlRow {
        part: part.to_string(),
        triangles,
        target,
        particles: geometry.len(),
        spacing: dx,
        surface_cells: cost.surface_cells,
        plan_seconds,
        fill_seconds,
        model_seconds,
    })
}

/// Times every file of `stl` and the reference cube at every size.
pub fn stl_timing(stl: &[PathBuf], sizes: &[usize], mut each: impl FnMut(&StlRow)) -> Result<Vec<StlRow>> {
    let mut rows = Vec::new();
    for &n in sizes {
        let cube = "{ type = \"box\", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0] }";
        let r = time_build("box", cube, n, Path::new("."))?;
        each(&r);
        rows.push(r);
        for file in stl {
            let full =
                std::fs::canonicalize(file).map_err(|source| calor::CalorError::Io { path: file.clone(), source })?;
            let dir = full.parent().unwrap_or(Path::new("/"));
            let name = full.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
            let shape = format!("{{ type = \"stl\", path = {name:?} }}");
            let r = time_build(&file.display().to_string(), &shape, n, dir)?;
            each(&r);
            rows.push(r);
        }
    }
    Ok(rows)
}
