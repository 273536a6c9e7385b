//! Reading a severity sweep: from a measured matched amplitude to the depth (or loss of
//! mesh stiffness) a model sweep gives it, for one crack geometry.
//!
//! Each geometry has two sweeps of the same simulated cracks. The first projects them on
//! the reference's signature (the crack's response near 1 mm): the most sensitive shape
//! for the small cracks detection is about, but one a deep crack's response moves away
//! from, so its amplitude stops rising (on the 19/48 rig near 4.7 mm of a 6.7 mm limit)
//! and depths past that point cannot be told apart with it. The second projects them on
//! the deepest swept crack's response (the deep signature), whose amplitude keeps rising
//! where the first saturates. A measurement is read on the first sweep while it lies
//! within it, and past its end on the second (never below the first's end); past both,
//! the depth lies between the last swept point and the geometry's depth limit.
//!
//! Plain curves in, numbers out: nothing here knows the reference that holds them.

/// One geometry's sweeps, as (x, amplitude) rising in both: x is the depth (m) or the
/// stiffness loss (0-1).
#[derive(Debug, Clone, Copy)]
pub struct Sweeps<'a> {
    /// On the reference's signature.
    pub near: &'a [(f64, f64)],
    /// On the deep signature (empty: none, past `near` only `[end, limit]` is known).
    pub deep: &'a [(f64, f64)],
    /// The largest x the geometry allows (its depth limit, or the largest loss reached).
    pub limit: f64,
}

/// How amplitudes map to x between and below a sweep's points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Amplitude ∝ depth² below the first point (a small crack's response grows as the
    /// square of its depth), linear between points.
    Depth,
    /// Amplitude ∝ loss below the first point (linear in the stiffness taken).
    Loss,
}

impl Shape {
    fn invert(self, pts: &[(f64, f64)], s: f64) -> Option<f64> {
        match self {
            Shape::Depth => invert(pts, s),
            Shape::Loss => invert_linear(pts, s),
        }
    }
}

impl Sweeps<'_> {
    /// x for amplitude `a` on the near sweep and, past its end, `deep` on the deep one:
    /// None past both (the geometry gives no larger amplitude before `limit`), and
    /// `upper` says which end a value past the near sweep stands for when there is no
    /// deep amplitude: its end (a lower bound) or the limit (an upper bound).
    fn read(&self, shape: Shape, a: f64, deep: Option<f64>, upper: bool) -> f64 {
        if let Some(x) = shape.invert(self.near, a.max(0.0)) {
            return x;
        }
        let end = self.near.last().map_or(0.0, |s| s.0);
        let past_deep = |x: Option<f64>| {
            x.map(|x| x.max(end)).unwrap_or(if upper {
                self.limit.max(end)
            } else {
                self.deep.last().map_or(end, |s| s.0.max(end))
            })
        };
        match deep {
            Some(d) if !self.deep.is_empty() => past_deep(shape.invert(self.deep, d.max(0.0))),
            _ => {
                if upper {
                    self.limit.max(end)
                } else {
                    end
                }
            }
        }
    }

    /// The point value of amplitude `a` (deep amplitude `deep` if measured): always a
    /// value, past every sweep the deepest swept point (a lower bound).
    pub fn point(&self, shape: Shape, a: f64, deep: Option<f64>) -> f64 {
        self.read(shape, a, deep, false)
    }

    /// The x range of amplitudes `a ± 2·sd` (and `deep ± 2·sd`): past the near sweep on
    /// the deep one, past both from the deepest swept point to the limit. The deep
    /// amplitude's noise is taken as the near one's `sd`: both are projections on a
    /// unit-norm shape of the same residual, whose spread per order they weigh alike
    /// where the shapes share their band.
    pub fn range(&self, shape: Shape, a: f64, sd: f64, deep: Option<f64>) -> [f64; 2] {
        let shift = |v: Option<f64>, k: f64| v.map(|d| d + k * 2.0 * sd);
        [
            self.read(shape, a - 2.0 * sd, shift(deep, -1.0), false),
            self.read(shape, a + 2.0 * sd, shift(deep, 1.0), true),
        ]
    }

    /// False when the geometry gives no amplitude as large as `a` at any swept depth,
    /// on the near sweep nor (when measured, `deep`) on the deep one: it cannot explain
    /// the measurement. Its deepest point lies at 97 % of its depth limit (or at the
    /// limit), so little is left beyond it. Without a deep sweep it is not known.
    pub fn reaches(&self, a: f64, deep: Option<f64>) -> bool {
        let top = |pts: &[(f64, f64)]| pts.last().map_or(0.0, |p| p.1);
        a <= top(self.near) || self.deep.is_empty() || deep.is_some_and(|d| d <= top(self.deep))
    }
}

/// The sweep's points up to the first that does not rise. The near sweep's amplitude
/// saturates for deep cracks (their shape moves away from the 1 mm signature: flat to
/// 0.45·fs it peaks near 3.5 mm at the defaults); past that depths cannot be told apart
/// on it, so the sweep ends there and the deep sweep takes over.
pub fn rising(pts: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for p in pts {
        if out.last().is_some_and(|l| p.1 <= l.1) {
            break;
        }
        out.push(p);
    }
    out
}

/// Inverts a monotone sweep (x, amplitude) at amplitude `s`: linear between points and
/// from (0, 0) to the first. None beyond the last point.
pub fn invert_linear(pts: &[(f64, f64)], s: f64) -> Option<f64> {
    let (x0, s0) = *pts.first()?;
    if s <= s0 {
        return Some(x0 * s / s0.max(1e-300));
    }
    for w in pts.windows(2) {
        let ((xa, sa), (xb, sb)) = (w[0], w[1]);
        if s <= sb {
            return Some(xa + (xb - xa) * (s - sa) / (sb - sa).max(1e-300));
        }
    }
    None
}

/// Inverts a monotone sweep (depth, amplitude) at amplitude `s`: linear between points,
/// amplitude ∝ depth² below the first. None beyond the last point.
pub fn invert(pts: &[(f64, f64)], s: f64) -> Option<f64> {
    let (q0, s0) = *pts.first()?;
    if s <= s0 {
        return Some(q0 * (s / s0.max(1e-300)).sqrt());
    }
    for w in pts.windows(2) {
        let ((qa, sa), (qb, sb)) = (w[0], w[1]);
        if s <= sb {
            return Some(qa + (qb - qa) * (s - sa) / (sb - sa).max(1e-300));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweep inversion: exact at the points, linear between, ∝ depth² below the
    /// first point, None beyond the last.
    #[test]
    fn invert_interpolates_the_sweep() {
        let pts = [(1.0, 2.0), (2.0, 6.0), (3.0, 7.0)];
        assert_eq!(invert(&pts, 2.0), Some(1.0));
        assert_eq!(invert(&pts, 4.0), Some(1.5));
        assert_eq!(invert(&pts, 7.0), Some(3.0));
        assert_eq!(invert(&pts, 0.5), Some(0.5));
        assert_eq!(invert(&pts, 7.5), None);
        assert_eq!(invert(&[], 1.0), None);
    }

    /// Within the near sweep the deep amplitude is not looked at; past it the deep sweep
    /// reads the depth (never below the near sweep's end); past both the value is the
    /// deepest swept point and the range runs to the limit; without a deep amplitude,
    /// past the near sweep is `[end, limit]` as a single sweep gives.
    #[test]
    fn the_deep_sweep_reads_past_the_near_one() {
        let near = [(1.0, 10.0), (2.0, 40.0), (3.0, 50.0)];
        let deep = [
            (1.0, 2.0),
            (2.0, 10.0),
            (3.0, 20.0),
            (4.0, 30.0),
            (5.0, 40.0),
        ];
        let s = Sweeps {
            near: &near,
            deep: &deep,
            limit: 6.0,
        };
        // Inside the near sweep: 25 → 1.5, whatever the deep amplitude says.
        assert_eq!(s.point(Shape::Depth, 25.0, Some(39.0)), 1.5);
        // Past it: the deep amplitude 35 → 4.5; a deep amplitude below the near end's
        // depth reads as the near end (3).
        assert_eq!(s.point(Shape::Depth, 60.0, Some(35.0)), 4.5);
        assert_eq!(s.point(Shape::Depth, 60.0, Some(5.0)), 3.0);
        // Past both: the deepest swept point as the value, the limit as the upper end.
        assert_eq!(s.point(Shape::Depth, 60.0, Some(45.0)), 5.0);
        assert_eq!(s.range(Shape::Depth, 60.0, 0.0, Some(45.0)), [5.0, 6.0]);
        // Noise: 60 ± 2·2.5 is past the near sweep at both ends; deep 35 ± 5 → 4..5.
        assert_eq!(s.range(Shape::Depth, 60.0, 2.5, Some(35.0)), [4.0, 5.0]);
        // The lower end inside the near sweep (48 → 2.8), the upper past it on the deep one.
        let [lo, hi] = s.range(Shape::Depth, 50.0, 1.0, Some(25.0));
        assert!(
            (lo - 2.8).abs() < 1e-12 && (hi - 3.7).abs() < 1e-12,
            "{lo} {hi}"
        );
        // No deep amplitude: [near end, limit].
        assert_eq!(s.point(Shape::Depth, 60.0, None), 3.0);
        assert_eq!(s.range(Shape::Depth, 60.0, 0.0, None), [3.0, 6.0]);
        // No deep sweep: the same.
        let single = Sweeps { deep: &[], ..s };
        assert_eq!(
            single.range(Shape::Depth, 60.0, 0.0, Some(35.0)),
            [3.0, 6.0]
        );
        // Loss: linear below the first point.
        assert_eq!(s.point(Shape::Loss, 5.0, None), 0.5);
    }
}
