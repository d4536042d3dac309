//! The resolved scene: what the geometry and the model build from.
//!
//! A [`Scene`] speaks in names (a body's material, a boundary's body and
//! faces, a contact's bodies). [`Setup::resolve`] turns a validated scene
//! into indices once: materials by index, each body with its shape,
//! material and initial temperature, for each face of each body the
//! boundaries that hold it, each boundary's condition, the sources and
//! probes by body, the contact conductances as a table over body pairs, and
//! the numerics. Below the scene layer nothing looks up a name: the names
//! kept here label messages only.
//!
//! Every refusal is validation's ([`super::validate`]); resolving a
//! validated scene cannot fail.

use std::path::PathBuf;

use glam::DVec3;

use super::{Condition, Numerics, Region, Scene, ShapeSpec};

/// A validated scene in indices: the input of [`crate::geometry::Geometry::build`]
/// and [`crate::model::Model::build`].
#[derive(Debug, Clone)]
pub struct Setup {
    /// Discretisation and solver settings.
    pub numerics: Numerics,
    /// Material properties, by material index (scene order).
    pub materials: Vec<Properties>,
    /// Bodies, by body index (scene order; a later body wins an overlap).
    pub bodies: Vec<BodySetup>,
    /// Boundaries, by boundary index (scene order).
    pub boundaries: Vec<BoundarySetup>,
    /// Volumetric sources, in scene order.
    pub sources: Vec<SourceSetup>,
    /// Probe points \[m\], by probe index (scene order).
    pub probes: Vec<Vec<DVec3>>,
    /// The folder STL paths are relative to.
    pub base_dir: PathBuf,
    /// Contact conductance h_c [W/(m² K)] of each body pair (a, b) at
    /// `a · bodies + b`, symmetric; `None` without a `[[contact]]`.
    contact: Vec<Option<f64>>,
    /// The `[[enclosure]]`s, in scene order (their boundaries name them).
    pub enclosures: Vec<super::Enclosure>,
}

/// A material's properties.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Properties {
    /// Density ρ [kg/m³], range (0, ∞).
    pub density: f64,
    /// Specific heat c [J/(kg K)], range (0, ∞).
    pub specific_heat: f64,
    /// Thermal conductivity k [W/(m K)], range (0, ∞).
    pub conductivity: f64,
}

impl Properties {
    /// Thermal diffusivity α = k/(ρc) [m²/s].
    pub fn diffusivity(&self) -> f64 {
        self.conductivity / (self.density * self.specific_heat)
    }
    /// Volumetric heat capacity ρc [J/(m³ K)].
    pub fn volumetric_capacity(&self) -> f64 {
        self.density * self.specific_heat
    }
}

/// A body.
#[derive(Debug, Clone)]
pub struct BodySetup {
    /// The body's name, for messages only.
    pub label: String,
    /// Its shape as written (an STL path relative to [`Setup::base_dir`]).
    pub shape: ShapeSpec,
    /// Its material's index into [`Setup::materials`].
    pub material: u32,
    /// Uniform temperature at t = 0 \[K\], range (0, ∞).
    pub initial_temperature: f64,
    /// For each face of the shape (in [`ShapeSpec::face_names`] order), the
    /// indices of the boundaries that name it, in scene order.
    pub faces: Vec<Vec<u32>>,
}

/// A boundary.
#[derive(Debug, Clone)]
pub struct BoundarySetup {
    /// Its body's index.
    pub body: u32,
    /// Only the part of its faces inside this box.
    pub region: Option<Region>,
    /// What it imposes.
    pub condition: Condition,
}

/// A volumetric source.
#[derive(Debug, Clone)]
pub struct SourceSetup {
    /// Its body's index.
    pub body: u32,
    /// Volumetric power q‴ [W/m³], finite, any sign (a number or a table in time).
    pub power_density: super::Value,
    /// Only the part of the body inside this box.
    pub region: Option<Region>,
}

impl SourceSetup {
    /// Whether the source heats a particle of body `body` at `p` \[m\] on a
    /// lattice of spacing `dx` \[m\]: its body, and inside its region (closed,
    /// within 10⁻⁹ dx).
    pub fn holds(&self, body: u32, p: DVec3, dx: f64) -> bool {
        body == self.body && self.region.is_none_or(|r| r.contains(p.to_array(), 1e-9 * dx))
    }
}

impl Setup {
    /// Resolves the names of a validated scene into indices.
    ///
    /// # Panics
    /// On a name that names nothing, which [`super::validate`] refuses
    /// ([`Scene::parse`] validates).
    pub fn resolve(scene: &Scene) -> Setup {
        let body_index = |name: &str| scene.body_index(name).expect("a validated scene's body name") as u32;
        let mut bodies: Vec<BodySetup> = scene
            .bodies
            .iter()
            .map(|b| BodySetup {
                label: b.name.clone(),
                shape: b.shape.clone(),
                material: scene
                    .materials
                    .iter()
                    .position(|m| m.name == b.material)
                    .expect("a validated scene's material name") as u32,
                initial_temperature: b.initial_temperature,
                faces: vec![Vec::new(); b.shape.face_names().len()],
            })
            .collect();
        let boundaries = scene
            .boundaries
            .iter()
            .enumerate()
            .map(|(k, bc)| {
                let body = body_index(&bc.body);
                let names = scene.bodies[body as usize].shape.face_names();
                for (f, name) in names.iter().enumerate() {
                    if bc.faces.iter().any(|x| x == name) {
                        bodies[body as usize].faces[f].push(k as u32);
                    }
                }
                BoundarySetup { body, region: bc.region, condition: bc.condition.clone() }
            })
            .collect();
        let sources = scene
            .sources
            .iter()
            .map(|s| SourceSetup {
                body: body_index(&s.body),
                power_density: s.power_density.clone(),
                region: s.region,
            })
            .collect();
        let nb = scene.bodies.len();
        let mut contact = vec![None; nb * nb];
        for c in &scene.contacts {
            let (a, b) = (body_index(&c.bodies[0]) as usize, body_index(&c.bodies[1]) as usize);
            contact[a * nb + b] = Some(c.conductance);
            contact[b * nb + a] = Some(c.conductance);
        }
        Setup {
            numerics: scene.numerics.clone(),
            materials: scene
                .materials
                .iter()
                .map(|m| Properties {
                    density: m.density,
                    specific_heat: m.specific_heat,
                    conductivity: m.conductivity,
                })
                .collect(),
            bodies,
            boundaries,
            sources,
            probes: scene
                .probes
                .iter()
                .map(|p| p.points.points().into_iter().map(DVec3::from_array).collect())
                .collect(),
            base_dir: scene.base_dir.clone(),
            contact,
            enclosures: scene.enclosures.clone(),
        }
    }

    /// The material of body `b`.
    pub fn material_of(&self, b: u32) -> &Properties {
        &self.materials[self.bodies[b as usize].material as usize]
    }

    /// The contact conductance h_c [W/(m² K)] declared between bodies `a`
    /// and `b`, if any.
    pub fn contact_conductance(&self, a: u32, b: u32) -> Option<f64> {
        self.contact[a as usize * self.bodies.len() + b as usize]
    }

    /// Whether any `[[contact]]` is declared.
    pub fn has_contacts(&self) -> bool {
        self.contact.iter().any(Option::is_some)
    }

    /// The boundary that holds point `p` of face `face` of body `b`: the
    /// first in scene order among those that name the face whose region
    /// (closed, within 10⁻⁹ of the point's magnitude) holds `p`; `None`
    /// where the face is insulated.
    ///
    /// Validation refuses regions of one face that share a piece of surface,
    /// so more than one holds `p` only on the seam of two regions that
    /// touch, which the first takes.
    pub fn boundary_at(&self, b: u32, face: u8, p: DVec3) -> Option<u32> {
        let tol = 1e-9 * (1.0 + p.abs().max_element());
        self.bodies[b as usize].faces[face as usize]
            .iter()
            .copied()
            .find(|&k| self.boundaries[k as usize].region.is_none_or(|r| r.contains(p.to_array(), tol)))
    }

    /// The condition of boundary `k`.
    pub fn condition(&self, k: u32) -> &Condition {
        &self.boundaries[k as usize].condition
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const TWO_PATCHES: &str = r#"
        [numerics]
        spacing = 0.1
        [[material]]
        name = "steel"
        density = 8000.0
        specific_heat = 500.0
        conductivity = 16.0
        [[material]]
        name = "copper"
        density = 8900.0
        specific_heat = 385.0
        conductivity = 400.0
        [[body]]
        name = "a"
        material = "copper"
        initial_temperature = 300.0
        shape = { type = "box", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0] }
        [[body]]
        name = "b"
        material = "steel"
        initial_temperature = 350.0
        shape = { type = "box", min = [1.0, 0.0, 0.0], max = [2.0, 1.0, 1.0] }
        [[boundary]]
        name = "left"
        body = "b"
        faces = ["y+", "z-"]
        region = { min = [1.0, 0.0, 0.0], max = [1.5, 1.0, 1.0] }
        type = "heat_flux"
        heat_flux = 10.0
        [[boundary]]
        name = "right"
        body = "b"
        faces = ["y+"]
        region = { min = [1.5, 0.0, 0.0], max = [2.0, 1.0, 1.0] }
        type = "temperature"
        temperature = 400.0
        [[source]]
        body = "b"
        power_density = 5.0
        [[contact]]
        bodies = ["b", "a"]
        conductance = 1000.0
    "#;

    #[test]
    fn names_become_indices() {
        let s = Setup::resolve(&Scene::parse(TWO_PATCHES, Path::new(".")).unwrap());
        assert_eq!(s.bodies[0].material, 1);
        assert_eq!(s.bodies[1].material, 0);
        assert_eq!(s.material_of(0).conductivity, 400.0);
        assert_eq!(s.material_of(1).conductivity, 16.0);
        // Box faces x-, x+, y-, y+, z-, z+: "left" holds y+ and z-, "right" y+.
        assert_eq!(s.bodies[1].faces, vec![vec![], vec![], vec![], vec![0, 1], vec![0], vec![]]);
        assert!(s.bodies[0].faces.iter().all(Vec::is_empty));
        assert_eq!(s.boundaries[1].body, 1);
        assert_eq!(s.sources[0].body, 1);
        assert_eq!(s.contact_conductance(0, 1), Some(1000.0));
        assert_eq!(s.contact_conductance(1, 0), Some(1000.0));
        assert_eq!(s.contact_conductance(0, 0), None);
    }

    #[test]
    fn a_point_goes_to_the_boundary_whose_region_holds_it_and_a_seam_to_the_first() {
        let s = Setup::resolve(&Scene::parse(TWO_PATCHES, Path::new(".")).unwrap());
        let y_plus = 3;
        assert_eq!(s.boundary_at(1, y_plus, DVec3::new(1.2, 1.0, 0.5)), Some(0));
        assert_eq!(s.boundary_at(1, y_plus, DVec3::new(1.8, 1.0, 0.5)), Some(1));
        // The seam x = 1.5 of two touching regions.
        assert_eq!(s.boundary_at(1, y_plus, DVec3::new(1.5, 1.0, 0.5)), Some(0));
        // A face no boundary names, and body a's faces, are insulated.
        assert_eq!(s.boundary_at(1, 2, DVec3::new(1.5, 0.0, 0.5)), None);
        assert_eq!(s.boundary_at(0, y_plus, DVec3::new(0.5, 1.0, 0.5)), None);
    }
}
