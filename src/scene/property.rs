//! Properties in temperature: a surface or material property written as a
//! number or as a table of (T, value) pairs (`docs/scene.md`, "Properties
//! in temperature"), as `emissivity = { temperature = [300.0, 1500.0],
//! value = [0.6, 0.8] }`.
//!
//! A table is piecewise linear between its pairs. Outside its range the end
//! values hold, nothing is refused: a measured table covers the range it was
//! measured over, and extending its end slopes could carry a property out of
//! its physical range (an emissivity above 1 or below 0) where holding the
//! end value keeps it there.

use serde::Deserialize;

/// A table of (T, value) pairs (see the module documentation).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureTable {
    /// Temperatures \[K\]: at least one, finite, > 0, strictly increasing.
    pub temperature: Vec<f64>,
    /// The value at each temperature, in the unit of the key that holds the
    /// table; as many as `temperature`, each in that key's range.
    pub value: Vec<f64>,
}

/// A number, or a table in temperature.
#[derive(Debug, Clone, PartialEq)]
pub enum Property {
    /// The same value at every temperature.
    Constant(f64),
    /// A value in temperature.
    Table(TemperatureTable),
}

/// A number reads as a constant and a table as a [`TemperatureTable`], whose
/// own refusals (a missing or unknown key, a wrong type) keep their key.
impl<'de> Deserialize<'de> for Property {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        super::schedule::number_or_table(
            d,
            "a number, or a table { temperature = [T, …], value = [v, …] }",
            Property::Constant,
            Property::Table,
        )
    }
}

impl Property {
    /// The value and its slope d(value)/dT at temperature `t` \[K\]: linear
    /// between pairs, the end values (slope 0) outside the range. At a pair
    /// the slope is the one of the piece above it.
    pub fn at(&self, t: f64) -> (f64, f64) {
        let table = match self {
            Property::Constant(v) => return (*v, 0.0),
            Property::Table(table) => table,
        };
        let (x, y) = (&table.temperature, &table.value);
        let n = x.len();
        if n == 1 || t <= x[0] {
            return (y[0], 0.0);
        }
        if t >= x[n - 1] {
            return (y[n - 1], 0.0);
        }
        let k = x.partition_point(|&b| b <= t) - 1;
        let slope = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
        (y[k] + slope * (t - x[k]), slope)
    }

    /// The values it takes: the constant, or the table's values (the range
    /// of a piecewise-linear table is that of its pairs).
    pub fn values(&self) -> &[f64] {
        match self {
            Property::Constant(v) => std::slice::from_ref(v),
            Property::Table(t) => &t.value,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_interpolate_with_their_slopes_and_hold_their_ends() {
        let p =
            Property::Table(TemperatureTable { temperature: vec![300.0, 500.0, 1000.0], value: vec![0.2, 0.6, 0.9] });
        assert_eq!(p.at(100.0), (0.2, 0.0));
        let (v, s) = p.at(400.0);
        assert!((v - 0.4).abs() < 1e-15 && (s - 0.002).abs() < 1e-15);
        let (v, s) = p.at(750.0);
        assert!((v - 0.75).abs() < 1e-15 && (s - 0.0006).abs() < 1e-15);
        assert_eq!(p.at(2000.0), (0.9, 0.0));
        assert_eq!(Property::Constant(0.7).at(1e4), (0.7, 0.0));
        assert_eq!(p.values(), &[0.2, 0.6, 0.9]);
    }

    #[test]
    fn the_scene_syntax_reads_numbers_and_tables() {
        #[derive(Deserialize)]
        struct K {
            a: Property,
            b: Property,
        }
        let k: K = toml::from_str("a = 1\nb = { temperature = [300.0, 900.0], value = [0.5, 0.7] }\n").unwrap();
        assert_eq!(k.a, Property::Constant(1.0));
        assert_eq!(k.b.values(), &[0.5, 0.7]);
        assert!(toml::from_str::<K>("a = 1.0\nb = { temperature = [300.0], values = [1.0] }\n").is_err());
    }
}
