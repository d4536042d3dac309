//! Values in time: a boundary value or a source's power density written as a
//! number or as a table of (t, value) breakpoints (`docs/scene.md`, "Values
//! in time").
//!
//! A table is piecewise linear between its breakpoints (`interpolation =
//! "linear"`, the default) or holds each breakpoint's value until the next
//! (`"step"`). Before its first time the first value holds and after its
//! last time the last: a table is a history whose end state lasts, as a
//! heater left on or a ramp that reached its plateau. The integrators land
//! on every breakpoint, so within one step each table is one linear piece
//! or one constant, and the step applies its exact mean
//! ([`Value::mean`]); the energy account integrates what was applied.

use serde::Deserialize;

/// How a table's value runs between two breakpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Linear between breakpoints (default).
    #[default]
    Linear,
    /// Each breakpoint's value holds until the next breakpoint.
    Step,
}

/// A table of (t, value) breakpoints (see the module documentation).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeTable {
    /// Breakpoint times \[s\]: at least one, finite, ≥ 0, strictly increasing.
    pub time: Vec<f64>,
    /// The value at each breakpoint, in the unit of the key that holds the
    /// table; as many as `time`, each in that key's range.
    pub value: Vec<f64>,
    /// Between breakpoints: `"linear"` (default) or `"step"`.
    #[serde(default)]
    pub interpolation: Interpolation,
}

/// A number, or a table in time.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// The same value at every time.
    Constant(f64),
    /// A value in time.
    Table(TimeTable),
}

/// A number reads as a constant and a table as a [`TimeTable`], whose own
/// refusals (a missing or unknown key, a wrong type) keep their key.
impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        number_or_table(d, "a number, or a table { time = [t, …], value = [v, …] }", Value::Constant, Value::Table)
    }
}

/// Reads a number as `constant(v)` and a table as `T` made into the result
/// by `table`: the one reading of the scene's values written as a number
/// or a table ([`Value`], [`super::Property`]). The table's own refusals
/// keep their key; anything else is refused as not `expecting`.
pub(super) fn number_or_table<'de, D, T, R>(
    d: D,
    expecting: &'static str,
    constant: fn(f64) -> R,
    table: fn(T) -> R,
) -> Result<R, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    struct V<T, R> {
        expecting: &'static str,
        constant: fn(f64) -> R,
        table: fn(T) -> R,
    }
    impl<'de, T: Deserialize<'de>, R> serde::de::Visitor<'de> for V<T, R> {
        type Value = R;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(self.expecting)
        }
        fn visit_f64<E>(self, v: f64) -> Result<R, E> {
            Ok((self.constant)(v))
        }
        fn visit_i64<E>(self, v: i64) -> Result<R, E> {
            Ok((self.constant)(v as f64))
        }
        fn visit_u64<E>(self, v: u64) -> Result<R, E> {
            Ok((self.constant)(v as f64))
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<R, A::Error> {
            T::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(self.table)
        }
    }
    d.deserialize_any(V { expecting, constant, table })
}

impl TimeTable {
    /// The index of the last breakpoint at or before `t` (0 before the first).
    fn segment(&self, t: f64) -> usize {
        self.time.partition_point(|&b| b <= t).saturating_sub(1)
    }

    /// The value at time `t` \[s\]; at a breakpoint of a step table, the
    /// value that starts there.
    fn at(&self, t: f64) -> f64 {
        let n = self.time.len();
        if t <= self.time[0] {
            return self.value[0];
        }
        if t >= self.time[n - 1] {
            return self.value[n - 1];
        }
        let k = self.segment(t);
        match self.interpolation {
            Interpolation::Step => self.value[k],
            Interpolation::Linear => {
                let s = (t - self.time[k]) / (self.time[k + 1] - self.time[k]);
                self.value[k] + s * (self.value[k + 1] - self.value[k])
            }
        }
    }

    /// The value at the start, the middle and the end of a span [p, q]
    /// with no breakpoint strictly inside: what the table runs through there
    /// (a step table holds the value that starts at p).
    fn piece(&self, p: f64, q: f64) -> [f64; 3] {
        match self.interpolation {
            Interpolation::Step => [self.at(p); 3],
            Interpolation::Linear => [self.at(p), self.at(0.5 * (p + q)), self.at(q)],
        }
    }
}

impl Value {
    /// The start, middle and end values over a span with no breakpoint
    /// strictly inside (see [`TimeTable::piece`]).
    fn piece(&self, p: f64, q: f64) -> [f64; 3] {
        match self {
            Value::Constant(v) => [*v; 3],
            Value::Table(t) => t.piece(p, q),
        }
    }

    /// ∫ a·b dt over [t0, t1] for the values `a` and `b` (`b` = 1 for one
    /// value's own integral), exactly: cut at every breakpoint of both,
    /// each factor is linear or constant on each piece, so their product is
    /// at most quadratic and Simpson's rule is exact on it.
    pub fn integral_of_product(a: &Value, b: &Value, t0: f64, t1: f64) -> f64 {
        let mut cuts: Vec<f64> = vec![t0];
        cuts.extend(a.breakpoints().iter().chain(b.breakpoints()).copied().filter(|&x| x > t0 && x < t1));
        cuts.push(t1);
        cuts.sort_by(f64::total_cmp);
        cuts.windows(2)
            .filter(|w| w[1] > w[0])
            .map(|w| {
                let (pa, pb) = (a.piece(w[0], w[1]), b.piece(w[0], w[1]));
                (pa[0] * pb[0] + 4.0 * pa[1] * pb[1] + pa[2] * pb[2]) / 6.0 * (w[1] - w[0])
            })
            .sum()
    }

    /// The value at time `t` \[s\].
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Value::Constant(v) => *v,
            Value::Table(table) => table.at(t),
        }
    }

    /// The exact mean over [t0, t1] \[s\], the value a step over that span
    /// applies; the value at t0 where the span is empty.
    pub fn mean(&self, t0: f64, t1: f64) -> f64 {
        match self {
            Value::Constant(v) => *v,
            Value::Table(_) if t1 > t0 => Value::integral_of_product(self, &Value::Constant(1.0), t0, t1) / (t1 - t0),
            Value::Table(table) => table.at(t0),
        }
    }

    /// The value just before time `t` \[s\], its left limit: at a step
    /// table's breakpoint the value that ends there (what the step that
    /// ended at `t` applied), elsewhere [`Value::at`].
    pub fn before(&self, t: f64) -> f64 {
        match self {
            Value::Table(table) if table.interpolation == Interpolation::Step => {
                let k = table.time.partition_point(|&b| b < t);
                table.value[k.saturating_sub(1)]
            }
            _ => self.at(t),
        }
    }

    /// Whether it varies in time (a table).
    pub fn varies(&self) -> bool {
        matches!(self, Value::Table(_))
    }

    /// The breakpoint times \[s\] (none for a constant).
    pub fn breakpoints(&self) -> &[f64] {
        match self {
            Value::Constant(_) => &[],
            Value::Table(table) => &table.time,
        }
    }

    /// Whether it holds one value over (t0, t1): a constant, or a step
    /// table (or a table's flat ends) with no breakpoint strictly inside.
    pub fn is_constant_over(&self, t0: f64, t1: f64) -> bool {
        match self {
            Value::Constant(_) => true,
            Value::Table(table) => {
                let (first, last) = (table.time[0], table.time[table.time.len() - 1]);
                t1 <= first
                    || t0 >= last
                    || (table.interpolation == Interpolation::Step && !table.time.iter().any(|&b| b > t0 && b < t1))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(time: &[f64], value: &[f64], interpolation: Interpolation) -> Value {
        Value::Table(TimeTable { time: time.to_vec(), value: value.to_vec(), interpolation })
    }

    #[test]
    fn linear_tables_interpolate_and_hold_their_ends() {
        let v = table(&[10.0, 20.0, 40.0], &[0.0, 100.0, 50.0], Interpolation::Linear);
        assert_eq!(v.at(0.0), 0.0);
        assert_eq!(v.at(15.0), 50.0);
        assert_eq!(v.at(30.0), 75.0);
        assert_eq!(v.at(100.0), 50.0);
        // ∫ over [0, 50]: 0 (flat) + 500 (ramp) + 1500 (down-ramp) + 500 (flat).
        assert!((v.mean(0.0, 50.0) * 50.0 - 2500.0).abs() < 1e-9);
        // Within one piece the mean is the midpoint value.
        assert!((v.mean(12.0, 18.0) - 50.0).abs() < 1e-12);
        assert!(!v.is_constant_over(12.0, 18.0));
        assert!(v.is_constant_over(0.0, 10.0) && v.is_constant_over(40.0, 90.0));
    }

    #[test]
    fn step_tables_hold_each_value_until_the_next_breakpoint() {
        let v = table(&[0.0, 10.0, 20.0], &[0.0, 1.0e4, 5.0e3], Interpolation::Step);
        assert_eq!(v.at(9.999), 0.0);
        assert_eq!(v.at(10.0), 1.0e4);
        assert_eq!(v.at(25.0), 5.0e3);
        assert_eq!((v.before(10.0), v.before(10.5), v.before(0.0)), (0.0, 1.0e4, 0.0));
        assert!((v.mean(5.0, 15.0) - 5.0e3).abs() < 1e-9);
        assert!((v.mean(0.0, 30.0) * 30.0 - (1.0e5 + 5.0e4)).abs() < 1e-6);
        assert!(v.is_constant_over(10.0, 20.0) && !v.is_constant_over(5.0, 15.0));
    }

    #[test]
    fn the_integral_of_a_product_of_tables_is_exact() {
        // h ramps 0 → 100 over [0, 10]; T∞ steps 300 → 500 at 5.
        let h = table(&[0.0, 10.0], &[0.0, 100.0], Interpolation::Linear);
        let t = table(&[0.0, 5.0], &[300.0, 500.0], Interpolation::Step);
        // ∫₀⁵ 10 s · 300 ds + ∫₅¹⁰ 10 s · 500 ds = 300·125 + 500·375.
        let exact = 300.0 * 125.0 + 500.0 * 375.0;
        assert!((Value::integral_of_product(&h, &t, 0.0, 10.0) - exact).abs() < 1e-9 * exact);
        // Two ramps: ∫₀¹⁰ (10 s)(s) ds = 10·1000/3.
        let s = table(&[0.0, 10.0], &[0.0, 10.0], Interpolation::Linear);
        assert!((Value::integral_of_product(&h, &s, 0.0, 10.0) - 1.0e4 / 3.0).abs() < 1e-9);
    }

    #[test]
    fn a_constant_is_the_same_at_every_time() {
        let v = Value::Constant(3.5);
        assert_eq!((v.at(1e9), v.mean(0.0, 7.0)), (3.5, 3.5));
        assert!(v.is_constant_over(0.0, 1e9) && !v.varies() && v.breakpoints().is_empty());
    }

    #[test]
    fn the_scene_syntax_reads_numbers_and_tables() {
        #[derive(Deserialize)]
        struct K {
            a: Value,
            b: Value,
        }
        let k: K =
            toml::from_str("a = 2.0\nb = { time = [0.0, 10.0], value = [0.0, 1.0e4], interpolation = \"step\" }\n")
                .unwrap();
        assert_eq!(k.a, Value::Constant(2.0));
        assert_eq!(k.b, table(&[0.0, 10.0], &[0.0, 1.0e4], Interpolation::Step));
        let bad = toml::from_str::<K>("a = 1.0\nb = { time = [0.0], values = [1.0] }\n");
        assert!(bad.is_err());
    }
}
