//! One machine's trend, bounded: the detector's per-revolution records folded into
//! buckets of one second (the last hour) and of one minute (the last three days), so a
//! page can show the last minutes to days without the server's memory growing with the
//! run. A bucket keeps the largest decision statistic of its records (a crossing of a
//! setpoint inside a bucket is never averaged away) and the latest of everything else.

use serde::Serialize;
use std::collections::VecDeque;

/// Fine buckets: one second each, for an hour.
pub const FINE_MS: u64 = 1_000;
pub const FINE_KEEP: usize = 3_600;
/// Coarse buckets: one minute each, for three days.
pub const COARSE_MS: u64 = 60_000;
pub const COARSE_KEEP: usize = 3 * 24 * 60;

/// One bucket of a trend: what the machine page plots. Missing values are NaN (null
/// in JSON).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point {
    /// Start of the bucket, milliseconds since the Unix epoch.
    pub t_ms: u64,
    /// Records folded into the bucket.
    pub n: u32,
    /// The worst state of the bucket's records (`State` spelling).
    pub state: &'static str,
    #[serde(serialize_with = "nan_null")]
    pub speed_rpm: f64,
    #[serde(serialize_with = "nan_null")]
    pub load_nm: f64,
    /// The decision relative to its ALERT threshold (ALERT at 1), largest in the bucket.
    #[serde(serialize_with = "nan_null")]
    pub sequential: f64,
    /// Matched-filter and window-power distances from the baseline (σ), largest.
    #[serde(serialize_with = "nan_null")]
    pub z_matched_fast: f64,
    #[serde(serialize_with = "nan_null")]
    pub z_matched_slow: f64,
    #[serde(serialize_with = "nan_null")]
    pub z_fast: f64,
    #[serde(serialize_with = "nan_null")]
    pub z_slow: f64,
    /// The paper's residual RMS and kurtosis (latest).
    #[serde(serialize_with = "nan_null")]
    pub residual_rms: f64,
    #[serde(serialize_with = "nan_null")]
    pub residual_kurtosis: f64,
    /// Severity: the estimate and its range (latest), mm.
    #[serde(serialize_with = "nan_null")]
    pub depth_mm: f64,
    #[serde(serialize_with = "nan_null")]
    pub depth_low_mm: f64,
    #[serde(serialize_with = "nan_null")]
    pub depth_high_mm: f64,
}

fn nan_null<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() {
        s.serialize_f64(*x)
    } else {
        s.serialize_none()
    }
}

/// Severity order of the state spellings (the worst wins a bucket).
fn rank(state: &str) -> u8 {
    match state {
        "DANGER" => 3,
        "ALERT" => 2,
        "OK" => 1,
        _ => 0,
    }
}

/// The larger of two values where NaN means missing.
fn max_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() {
        b
    } else if b.is_nan() {
        a
    } else {
        a.max(b)
    }
}

impl Point {
    /// One record as a point of its own (`t_ms` its time).
    pub fn single(t_ms: u64, state: &'static str) -> Self {
        let n = f64::NAN;
        Self {
            t_ms,
            n: 1,
            state,
            speed_rpm: n,
            load_nm: n,
            sequential: n,
            z_matched_fast: n,
            z_matched_slow: n,
            z_fast: n,
            z_slow: n,
            residual_rms: n,
            residual_kurtosis: n,
            depth_mm: n,
            depth_low_mm: n,
            depth_high_mm: n,
        }
    }

    /// Folds a later record `p` into this bucket.
    fn fold(&mut self, p: &Point) {
        self.n += p.n;
        if rank(p.state) >= rank(self.state) {
            self.state = p.state;
        }
        self.sequential = max_nan(self.sequential, p.sequential);
        self.z_matched_fast = max_nan(self.z_matched_fast, p.z_matched_fast);
        self.z_matched_slow = max_nan(self.z_matched_slow, p.z_matched_slow);
        self.z_fast = max_nan(self.z_fast, p.z_fast);
        self.z_slow = max_nan(self.z_slow, p.z_slow);
        let latest = |a: &mut f64, b: f64| {
            if !b.is_nan() {
                *a = b;
            }
        };
        latest(&mut self.speed_rpm, p.speed_rpm);
        latest(&mut self.load_nm, p.load_nm);
        latest(&mut self.residual_rms, p.residual_rms);
        latest(&mut self.residual_kurtosis, p.residual_kurtosis);
        latest(&mut self.depth_mm, p.depth_mm);
        latest(&mut self.depth_low_mm, p.depth_low_mm);
        latest(&mut self.depth_high_mm, p.depth_high_mm);
    }
}

/// Buckets of one width, the newest last, at most `keep`.
#[derive(Debug, Clone)]
struct Tier {
    width_ms: u64,
    keep: usize,
    points: VecDeque<Point>,
}

impl Tier {
    fn new(width_ms: u64, keep: usize) -> Self {
        Self {
            width_ms,
            keep,
            points: VecDeque::new(),
        }
    }

    /// Adds a record; returns true when it opened a new bucket. A record older than the
    /// newest bucket (a clock step back) folds into the newest.
    fn add(&mut self, p: &Point) -> bool {
        let start = p.t_ms - p.t_ms % self.width_ms;
        match self.points.back_mut() {
            Some(last) if start <= last.t_ms => {
                last.fold(p);
                false
            }
            _ => {
                let mut b = *p;
                b.t_ms = start;
                self.points.push_back(b);
                if self.points.len() > self.keep {
                    self.points.pop_front();
                }
                true
            }
        }
    }

    fn since(&self, t_ms: u64) -> impl Iterator<Item = &Point> {
        let i = self
            .points
            .partition_point(|p| p.t_ms + self.width_ms <= t_ms);
        self.points.range(i..)
    }
}

/// A machine's trend in both tiers.
#[derive(Debug, Clone)]
pub struct Trend {
    fine: Tier,
    coarse: Tier,
}

impl Default for Trend {
    fn default() -> Self {
        Self {
            fine: Tier::new(FINE_MS, FINE_KEEP),
            coarse: Tier::new(COARSE_MS, COARSE_KEEP),
        }
    }
}

impl Trend {
    /// Adds one record.
    pub fn add(&mut self, p: &Point) {
        self.fine.add(p);
        self.coarse.add(p);
    }

    /// The latest fine bucket (what a live page appends).
    pub fn latest(&self) -> Option<&Point> {
        self.fine.points.back()
    }

    /// Buckets ending after `since_ms`: fine ones where the fine tier reaches back that
    /// far, else coarse ones up to where the fine tier starts, then the fine ones.
    pub fn since(&self, since_ms: u64) -> Vec<Point> {
        let fine_start = self.fine.points.front().map_or(u64::MAX, |p| p.t_ms);
        let mut out: Vec<Point> = Vec::new();
        if since_ms < fine_start {
            out.extend(
                self.coarse
                    .since(since_ms)
                    .take_while(|p| p.t_ms + COARSE_MS <= fine_start)
                    .copied(),
            );
        }
        out.extend(self.fine.since(since_ms).copied());
        out
    }

    /// Buckets held (both tiers): the store's memory is bounded by this.
    pub fn len(&self) -> usize {
        self.fine.points.len() + self.coarse.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t_ms: u64, seq: f64, state: &'static str) -> Point {
        Point {
            sequential: seq,
            speed_rpm: t_ms as f64,
            ..Point::single(t_ms, state)
        }
    }

    #[test]
    fn a_bucket_keeps_the_largest_statistic_the_worst_state_and_the_latest_value() {
        let mut t = Trend::default();
        t.add(&rec(10_100, 0.2, "OK"));
        t.add(&rec(10_400, 1.7, "ALERT"));
        t.add(&rec(10_900, 0.9, "OK"));
        let p = t.since(0);
        assert_eq!(p.len(), 1);
        assert_eq!((p[0].t_ms, p[0].n), (10_000, 3));
        assert_eq!(p[0].sequential, 1.7);
        assert_eq!(p[0].state, "ALERT");
        assert_eq!(p[0].speed_rpm, 10_900.0);
        // NaN is missing, not the largest.
        t.add(&rec(10_950, f64::NAN, "OK"));
        assert_eq!(t.since(0)[0].sequential, 1.7);
    }

    #[test]
    fn the_tiers_stay_bounded_and_a_long_query_joins_coarse_then_fine() {
        let mut t = Trend::default();
        // Four hours at four records a second.
        let end = 4 * 3_600_000u64;
        for i in 0..end / 250 {
            t.add(&rec(i * 250, 0.1, "OK"));
        }
        assert_eq!(t.fine.points.len(), FINE_KEEP);
        assert_eq!(t.coarse.points.len(), 4 * 60);
        let all = t.since(0);
        let fine_start = end - FINE_KEEP as u64 * FINE_MS;
        let coarse: Vec<_> = all.iter().filter(|p| p.t_ms < fine_start).collect();
        assert_eq!(coarse.len(), 3 * 60, "the three hours before the fine tier");
        assert!(
            all.windows(2).all(|w| w[0].t_ms < w[1].t_ms),
            "time ordered"
        );
        assert_eq!(all.last().unwrap().n, 4);
        // The last minute: fine buckets only.
        let last = t.since(end - 60_000);
        assert_eq!(last.len(), 60);
    }
}
