//! Value checks on a parsed scene: every rule of `docs/scene.md` that serde's
//! shape checks cannot see. Each error names the table, the key and the reason.

use super::*;

fn finite(table: &str, key: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CalorError::invalid(table, key, format!("must be a finite number, got {v}")))
    }
}

fn positive(table: &str, key: &str, v: f64) -> Result<f64> {
    finite(table, key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(CalorError::invalid(table, key, format!("must be positive, got {v}")))
    }
}

fn non_negative(table: &str, key: &str, v: f64) -> Result<f64> {
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(CalorError::invalid(table, key, format!("must be finite and ≥ 0, got {v}")))
    }
}

/// The axis of a table: its key (`time`, `temperature`), unit, what its
/// entries must be, and the word for one that is not above the last.
struct Axis {
    key: &'static str,
    unit: &'static str,
    check: fn(&str, &str, f64) -> Result<f64>,
    after: &'static str,
}

/// A table's breakpoints `x` along `axis` and its `values`: at least one,
/// one value per breakpoint, the breakpoints passing the axis's check and
/// strictly increasing, each value passing `check`; every refusal names its
/// entry (`heat_flux.time[2]`, `emissivity.value[1]`).
fn breakpoints(
    table: &str,
    key: &str,
    axis: &Axis,
    x: &[f64],
    values: &[f64],
    check: fn(&str, &str, f64) -> Result<f64>,
) -> Result<()> {
    let a = axis.key;
    if x.is_empty() {
        return Err(CalorError::invalid(table, format!("{key}.{a}"), format!("must hold at least one {a}")));
    }
    if values.len() != x.len() {
        return Err(CalorError::invalid(
            table,
            format!("{key}.value"),
            format!("holds {} values for {} {a}s", values.len(), x.len()),
        ));
    }
    for (i, &xi) in x.iter().enumerate() {
        (axis.check)(table, &format!("{key}.{a}[{i}]"), xi)?;
        if i > 0 && xi <= x[i - 1] {
            return Err(CalorError::invalid(
                table,
                format!("{key}.{a}[{i}]"),
                format!(
                    "{xi} {u} is not {} the {a} before it, {} {u}: {a}s must increase",
                    axis.after,
                    x[i - 1],
                    u = axis.unit
                ),
            ));
        }
    }
    for (i, &v) in values.iter().enumerate() {
        check(table, &format!("{key}.value[{i}]"), v)?;
    }
    Ok(())
}

/// A number or a table in time ([`Value`]): a number passes `check`; a
/// table has as many values as times, at least one, its times finite, ≥ 0
/// and strictly increasing, and each value passes `check` (the key then
/// names the entry, `heat_flux.value[2]`).
fn value(table: &str, key: &str, v: &Value, check: fn(&str, &str, f64) -> Result<f64>) -> Result<()> {
    match v {
        Value::Constant(c) => check(table, key, *c).map(drop),
        Value::Table(t) => {
            let axis = Axis { key: "time", unit: "s", check: non_negative, after: "after" };
            breakpoints(table, key, &axis, &t.time, &t.value, check)
        }
    }
}

/// A number or a table in temperature ([`Property`]): a number passes
/// `check`; a table has as many values as temperatures, at least one, its
/// temperatures finite, > 0 and strictly increasing, and each value passes
/// `check` (the key then names the entry, `emissivity.value[1]`).
fn property(table: &str, key: &str, p: &Property, check: fn(&str, &str, f64) -> Result<f64>) -> Result<()> {
    match p {
        Property::Constant(c) => check(table, key, *c).map(drop),
        Property::Table(t) => {
            let axis = Axis { key: "temperature", unit: "K", check: positive, after: "above" };
            breakpoints(table, key, &axis, &t.temperature, &t.value, check)
        }
    }
}

/// An emissivity in (0, 1].
fn emissivity(table: &str, key: &str, v: f64) -> Result<f64> {
    positive(table, key, v)?;
    if v > 1.0 {
        return Err(CalorError::invalid(table, key, format!("must be in (0, 1], got {v}")));
    }
    Ok(v)
}

/// A wall's radiation: ε in (0, 1] (a number or a table in T), T_sur > 0 K.
fn radiating(table: &str, r: &Radiation) -> Result<()> {
    property(table, "emissivity", &r.emissivity, emissivity)?;
    value(table, "surroundings_temperature", &r.surroundings_temperature, positive)
}

fn point(table: &str, key: &str, p: [f64; 3]) -> Result<()> {
    for v in p {
        finite(table, key, v)?;
    }
    Ok(())
}

fn unique<'a>(table: &str, names: impl Iterator<Item = &'a str>) -> Result<()> {
    let mut seen = std::collections::HashSet::new();
    for (i, n) in names.enumerate() {
        if n.is_empty() {
            return Err(CalorError::invalid(format!("{table}[{i}]"), "name", "must not be empty"));
        }
        if !seen.insert(n) {
            return Err(CalorError::invalid(
                format!("{table}[{i}]"),
                "name",
                format!("`{n}` is used by an earlier {table}"),
            ));
        }
    }
    Ok(())
}

fn region(table: &str, r: &Option<Region>) -> Result<()> {
    if let Some(r) = r {
        point(table, "region.min", r.min)?;
        point(table, "region.max", r.max)?;
        for a in 0..3 {
            if r.min[a] > r.max[a] {
                return Err(CalorError::invalid(
                    table,
                    "region",
                    format!("min[{a}] = {} is above max[{a}] = {}", r.min[a], r.max[a]),
                ));
            }
        }
    }
    Ok(())
}

/// Whether two closed regions share a piece of positive measure (in every
/// axis where both have extent) or, in axes where one is flat, touch.
fn regions_overlap(a: &Option<Region>, b: &Option<Region>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => (0..3).all(|k| {
            let lo = a.min[k].max(b.min[k]);
            let hi = a.max[k].min(b.max[k]);
            let both_thick = a.max[k] > a.min[k] && b.max[k] > b.min[k];
            if both_thick {
                lo < hi
            } else {
                lo <= hi
            }
        }),
        _ => true,
    }
}

/// Checks every value of a parsed scene.
pub fn validate(s: &Scene) -> Result<()> {
    let n = &s.numerics;
    let t = "numerics";
    positive(t, "spacing", n.spacing)?;
    finite(t, "smoothing_length_ratio", n.smoothing_length_ratio)?;
    if !(1.0..=3.0).contains(&n.smoothing_length_ratio) {
        return Err(CalorError::invalid(
            t,
            "smoothing_length_ratio",
            format!("must be in [1.0, 3.0], got {}", n.smoothing_length_ratio),
        ));
    }
    if let TimeStep::Fixed(dt) = n.time_step {
        positive(t, "time_step", dt)?;
    }
    positive(t, "safety_factor", n.safety_factor)?;
    if n.safety_factor > 1.0 {
        return Err(CalorError::invalid(t, "safety_factor", format!("must be in (0, 1], got {}", n.safety_factor)));
    }
    if let Some(tol) = n.solver_tolerance {
        positive(t, "solver_tolerance", tol)?;
        if tol > 0.1 {
            return Err(CalorError::invalid(t, "solver_tolerance", format!("must be in (0, 0.1], got {tol}")));
        }
    }
    if !MAX_STAGES_RANGE.contains(&n.max_stages) {
        return Err(CalorError::invalid(
            t,
            "max_stages",
            format!("must be in [{}, {}], got {}", MAX_STAGES_RANGE.start(), MAX_STAGES_RANGE.end(), n.max_stages),
        ));
    }
    if !(1e-3..=1e3).contains(&n.flat_face_regularization) {
        return Err(CalorError::invalid(
            t,
            "flat_face_regularization",
            format!("must be in [1e-3, 1e3], got {}", n.flat_face_regularization),
        ));
    }
    if !(n.step_fraction > 0.0 && n.step_fraction <= 10.0) {
        return Err(CalorError::invalid(t, "step_fraction", format!("must be in (0, 10], got {}", n.step_fraction)));
    }
    if let Some(tol) = n.radiation_tolerance {
        positive(t, "radiation_tolerance", tol)?;
        if tol > 0.1 {
            return Err(CalorError::invalid(t, "radiation_tolerance", format!("must be in (0, 0.1], got {tol}")));
        }
    }
    if !(1..=10_000).contains(&n.radiation_max_iterations) {
        return Err(CalorError::invalid(
            t,
            "radiation_max_iterations",
            format!("must be in [1, 10000], got {}", n.radiation_max_iterations),
        ));
    }
    if !(1..=1_000_000).contains(&n.solver_max_iterations) {
        return Err(CalorError::invalid(
            t,
            "solver_max_iterations",
            format!("must be in [1, 1000000], got {}", n.solver_max_iterations),
        ));
    }

    if s.materials.is_empty() {
        return Err(CalorError::invalid("material", "(table)", "at least one [[material]] is required"));
    }
    unique("material", s.materials.iter().map(|m| m.name.as_str()))?;
    for (i, m) in s.materials.iter().enumerate() {
        let t = format!("material[{i}]");
        positive(&t, "density", m.density)?;
        positive(&t, "specific_heat", m.specific_heat)?;
        positive(&t, "conductivity", m.conductivity)?;
    }

    if s.bodies.is_empty() {
        return Err(CalorError::invalid("body", "(table)", "at least one [[body]] is required"));
    }
    unique("body", s.bodies.iter().map(|b| b.name.as_str()))?;
    for (i, b) in s.bodies.iter().enumerate() {
        let t = format!("body[{i}]");
        if !s.materials.iter().any(|m| m.name == b.material) {
            return Err(CalorError::invalid(&t, "material", format!("no [[material]] is named `{}`", b.material)));
        }
        positive(&t, "initial_temperature", b.initial_temperature)?;
        shape(&t, &b.shape, &s.base_dir, s.confined)?;
    }

    unique("boundary", s.boundaries.iter().map(|b| b.name.as_str()))?;
    for (i, b) in s.boundaries.iter().enumerate() {
        let t = format!("boundary[{i}]");
        let Some(body) = s.bodies.iter().find(|x| x.name == b.body) else {
            return Err(CalorError::invalid(&t, "body", format!("no [[body]] is named `{}`", b.body)));
        };
        if b.faces.is_empty() {
            return Err(CalorError::invalid(&t, "faces", "must name at least one face"));
        }
        let names = body.shape.face_names();
        for f in &b.faces {
            if !names.contains(&f.as_str()) {
                return Err(CalorError::invalid(
                    &t,
                    "faces",
                    format!("body `{}` has no face `{f}` (its faces: {})", body.name, names.join(", ")),
                ));
            }
        }
        region(&t, &b.region)?;
        match &b.condition {
            Condition::HeatFlux { heat_flux } => value(&t, "heat_flux", heat_flux, finite)?,
            Condition::Temperature { temperature } => value(&t, "temperature", temperature, positive)?,
            Condition::Convection { heat_transfer_coefficient: h, ambient_temperature } => {
                value(&t, "heat_transfer_coefficient", h, non_negative)?;
                value(&t, "ambient_temperature", ambient_temperature, positive)?;
            }
            Condition::Radiation { radiation } => radiating(&t, radiation)?,
            Condition::ConvectionRadiation { heat_transfer_coefficient: h, ambient_temperature, radiation } => {
                value(&t, "heat_transfer_coefficient", h, non_negative)?;
                value(&t, "ambient_temperature", ambient_temperature, positive)?;
                radiating(&t, radiation)?;
            }
            Condition::Coupled { emissivity: Some(e) } => property(&t, "emissivity", e, emissivity)?,
            Condition::Coupled { emissivity: None } => {}
            Condition::Enclosure { enclosure, emissivity: e } => {
                if !s.enclosures.iter().any(|x| &x.name == enclosure) {
                    let names: Vec<&str> = s.enclosures.iter().map(|x| x.name.as_str()).collect();
                    return Err(CalorError::invalid(
                        &t,
                        "enclosure",
                        format!("no [[enclosure]] is named `{enclosure}` (the scene's: {})", names.join(", ")),
                    ));
                }
                property(&t, "emissivity", e, emissivity)?;
            }
        }
        for (j, e) in s.boundaries[..i].iter().enumerate() {
            if e.body == b.body && e.faces.iter().any(|f| b.faces.contains(f)) && regions_overlap(&e.region, &b.region)
            {
                let f = e.faces.iter().find(|f| b.faces.contains(f)).expect("common face");
                return Err(CalorError::invalid(
                    &t,
                    "faces",
                    format!("face `{f}` of body `{}` is already claimed by boundary[{j}] `{}`", b.body, e.name),
                ));
            }
        }
    }

    for (i, src) in s.sources.iter().enumerate() {
        let t = format!("source[{i}]");
        if s.body_index(&src.body).is_none() {
            return Err(CalorError::invalid(&t, "body", format!("no [[body]] is named `{}`", src.body)));
        }
        value(&t, "power_density", &src.power_density, finite)?;
        region(&t, &src.region)?;
    }

    for (i, c) in s.contacts.iter().enumerate() {
        let t = format!("contact[{i}]");
        for name in &c.bodies {
            if s.body_index(name).is_none() {
                return Err(CalorError::invalid(&t, "bodies", format!("no [[body]] is named `{name}`")));
            }
        }
        if c.bodies[0] == c.bodies[1] {
            return Err(CalorError::invalid(
                &t,
                "bodies",
                format!("names body `{}` twice; a contact joins two bodies", c.bodies[0]),
            ));
        }
        positive(&t, "conductance", c.conductance)?;
        if let Some(j) = s.contacts[..i].iter().position(|d| {
            (d.bodies[0] == c.bodies[0] && d.bodies[1] == c.bodies[1])
                || (d.bodies[0] == c.bodies[1] && d.bodies[1] == c.bodies[0])
        }) {
            return Err(CalorError::invalid(
                &t,
                "bodies",
                format!("bodies `{}` and `{}` already have contact[{j}]", c.bodies[0], c.bodies[1]),
            ));
        }
    }

    for (i, e) in s.enclosures.iter().enumerate() {
        let t = format!("enclosure[{i}]");
        if s.enclosures[..i].iter().any(|x| x.name == e.name) {
            return Err(CalorError::invalid(&t, "name", format!("`{}` is used twice", e.name)));
        }
        if let Some(ts) = e.surroundings_temperature {
            positive(&t, "surroundings_temperature", ts)?;
        }
        if !(16..=1_000_000).contains(&e.rays) {
            return Err(CalorError::invalid(&t, "rays", format!("must be in [16, 1e6], got {}", e.rays)));
        }
        let named = |b: &crate::scene::Boundary| matches!(&b.condition, Condition::Enclosure { enclosure, .. } if *enclosure == e.name);
        if !s.boundaries.iter().any(named) {
            return Err(CalorError::invalid(
                &t,
                "name",
                format!("no boundary of type \"enclosure\" names `{}`: an enclosure needs surfaces", e.name),
            ));
        }
    }

    if let Some(r) = &s.run {
        positive("run", "end_time", r.end_time)?;
        for (k, &ot) in r.output_times.iter().enumerate() {
            finite("run", "output_times", ot)?;
            if ot < 0.0 || ot > r.end_time {
                return Err(CalorError::invalid(
                    "run",
                    "output_times",
                    format!("output_times[{k}] = {ot} is outside [0, end_time = {}]", r.end_time),
                ));
            }
            if k > 0 && ot <= r.output_times[k - 1] {
                return Err(CalorError::invalid(
                    "run",
                    "output_times",
                    format!("must increase: output_times[{k}] = {ot} follows {}", r.output_times[k - 1]),
                ));
            }
        }
        if let Some(se) = r.snapshot_every {
            positive("run", "snapshot_every", se)?;
        }
    }

    unique("probe", s.probes.iter().map(|p| p.name.as_str()))?;
    for (i, p) in s.probes.iter().enumerate() {
        let t = format!("probe[{i}]");
        match &p.points {
            ProbePoints::Line { from, to, count } => {
                point(&t, "points.from", *from)?;
                point(&t, "points.to", *to)?;
                if *count == 0 || *count > 1_000_000 {
                    return Err(CalorError::invalid(
                        &t,
                        "points.count",
                        format!("must be in [1, 1000000], got {count}"),
                    ));
                }
                if *count == 1 && from != to {
                    return Err(CalorError::invalid(&t, "points.count", "must be at least 2 when from ≠ to"));
                }
            }
            ProbePoints::List(v) => {
                if v.is_empty() {
                    return Err(CalorError::invalid(&t, "points", "must hold at least one point"));
                }
                for q in v {
                    point(&t, "points", *q)?;
                }
            }
        }
    }
    Ok(())
}

/// Checks a shape's parameters (its cost is [`crate::geometry::BuildCost`]'s).
fn shape(t: &str, s: &ShapeSpec, base: &Path, confined: bool) -> Result<()> {
    match s {
        ShapeSpec::Box { min, max } => {
            point(t, "shape.min", *min)?;
            point(t, "shape.max", *max)?;
            for a in 0..3 {
                if max[a] <= min[a] {
                    return Err(CalorError::invalid(
                        t,
                        "shape.max",
                        format!("max[{a}] = {} must exceed min[{a}] = {}", max[a], min[a]),
                    ));
                }
            }
            Ok(())
        }
        ShapeSpec::Cylinder { base, axis, radius } => {
            point(t, "shape.base", *base)?;
            point(t, "shape.axis", *axis)?;
            positive(t, "shape.radius", *radius)?;
            let len = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len <= 0.0 {
                return Err(CalorError::invalid(t, "shape.axis", "must have non-zero length"));
            }
            Ok(())
        }
        ShapeSpec::Sphere { center, radius } => {
            point(t, "shape.center", *center)?;
            positive(t, "shape.radius", *radius)?;
            Ok(())
        }
        ShapeSpec::Stl { path, scale } => {
            positive(t, "shape.scale", *scale)?;
            // Lexical first: a confined scene learns nothing about files
            // outside its folder, not even whether they exist.
            if confined
                && (path.is_absolute() || path.components().any(|c| matches!(c, std::path::Component::ParentDir)))
            {
                return Err(CalorError::invalid(
                    t,
                    "shape.path",
                    format!(
                        "`{}`: a scene sent to the daemon names STL files inside its folder only (relative, no `..`)",
                        path.display()
                    ),
                ));
            }
            if !base.join(path).is_file() {
                return Err(CalorError::invalid(
                    t,
                    "shape.path",
                    format!("no file `{}` (relative to the scene's folder)", path.display()),
                ));
            }
            Ok(())
        }
    }
}
