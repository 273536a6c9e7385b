//! The baselines a detector has for one machine, one per operating point it has learnt,
//! and the `--baseline` file that keeps them across restarts.
//!
//! Why several: a detector that leaves its operating point (a speed step) and comes
//! back must judge at once with the baseline it already has. Relearning at a known
//! point would learn from a gear that may be cracked by now: its template would take
//! the crack's signature in, and the residual of the healthy gear, once the crack is
//! gone, would then show that signature inverted (a false ALERT). Learning happens only
//! at an operating point no stored baseline serves. A baseline that serves is used with
//! a reference built at its own operating point, the one it was learnt against (its
//! template is a function of the speed deviation from that point: the plant's ±0.3 %
//! speed fluctuation is wider than a baseline's span, so the point the speed happens to
//! be at on return would shift it by several of the template's scale).
//!
//! Their text form is JSON, `{"format_version": 1, "baselines": [Baseline, ...]}`
//! ([`Baselines::to_json`], [`Baselines::from_json`]); a text without the version (the
//! earlier format) reads as version 1, and one holding one bare [`Baseline`] (the format
//! before that) as a library of one. Reading and writing the file is the daemon's
//! (`gearwatch_daemon::baseline_store`): this layer touches no file.

use super::baseline::Baseline;
use super::cross_load::{self, CrossLoad};
use super::reference::Reference;
use super::settings::DetectorConfig;

/// At most this many baselines are kept; beyond it the one learnt longest ago goes
/// (each is some hundreds of KiB).
pub const MAX_BASELINES: usize = 32;

/// Where a stored baseline came from (the status's `baseline_origin`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// Read from the `--baseline` file at start.
    File,
    /// Learnt by this process.
    Learnt,
}

/// The baselines of one machine, oldest first.
#[derive(Debug, Clone, Default)]
pub struct Baselines {
    list: Vec<(Baseline, Origin)>,
}

/// The version of the text form written by [`Baselines::to_json`]; a newer one is refused
/// rather than half understood.
pub const FORMAT_VERSION: u32 = 1;

#[derive(serde::Serialize)]
struct FileOut<'a> {
    format_version: u32,
    baselines: Vec<&'a Baseline>,
}

#[derive(serde::Deserialize)]
struct FileIn {
    #[serde(default = "first_version")]
    format_version: u32,
    baselines: Vec<Baseline>,
}

fn first_version() -> u32 {
    1
}

/// True when `b` may serve the operating point (rpm, N·m) at `bins` resolution: within
/// half the re-learning tolerances. A running monitor keeps judging with its baseline
/// up to the whole tolerance (a drift that never triggers a new reference), so half is
/// inside what it already trusts; and the point is the tachometer's reading when the
/// change was seen, which the plant's speed fluctuation (±0.3 %) moves from one visit
/// of the same set point to the next by more than a tighter window would allow.
pub fn serves(b: &Baseline, speed_rpm: f64, load_nm: f64, bins: usize, c: &DetectorConfig) -> bool {
    b.bins == bins
        && (b.speed_rpm - speed_rpm).abs() <= speed_rpm * c.speed_tolerance_pct / 200.0
        && (b.load_nm - load_nm).abs() <= load_nm.abs().max(1.0) * c.load_tolerance_pct / 200.0
}

impl Baselines {
    /// Reads the text form (any earlier format too). The error names what was wrong.
    pub fn from_json(text: &str) -> Result<Self, String> {
        let list = match serde_json::from_str::<FileIn>(text) {
            Ok(f) if f.format_version > FORMAT_VERSION => {
                return Err(format!(
                    "format_version {} is newer than this detector's {FORMAT_VERSION}",
                    f.format_version
                ));
            }
            Ok(f) => f.baselines,
            Err(lib) => match serde_json::from_str::<Baseline>(text) {
                Ok(b) => vec![b],
                Err(_) => return Err(format!("not a baseline file: {lib}")),
            },
        };
        Ok(Self {
            list: list
                .into_iter()
                .map(|mut b| {
                    // Files from before the null model knew its lag count: one lag per
                    // bin, as `estimate_null` counts them.
                    if let Some(n) = b.null.as_mut()
                        && n.lag_count < 1.0
                    {
                        n.lag_count = b.bins as f64;
                    }
                    (b, Origin::File)
                })
                .collect(),
        })
    }

    /// The text form of every baseline, with [`FORMAT_VERSION`].
    pub fn to_json(&self) -> Result<String, String> {
        let out = FileOut {
            format_version: FORMAT_VERSION,
            baselines: self.list.iter().map(|(b, _)| b).collect(),
        };
        serde_json::to_string(&out).map_err(|e| e.to_string())
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The stored baseline nearest to the operating point among those that serve it;
    /// `bins`: only those of this angle-domain resolution (`None`: any, for choosing
    /// the point to build the reference at before its resolution is known).
    pub fn for_point(
        &self,
        speed_rpm: f64,
        load_nm: f64,
        bins: Option<usize>,
        c: &DetectorConfig,
    ) -> Option<(&Baseline, Origin)> {
        let distance = |b: &Baseline| {
            ((b.speed_rpm - speed_rpm) / speed_rpm.max(1.0)).abs()
                + ((b.load_nm - load_nm) / load_nm.abs().max(1.0)).abs()
        };
        self.list
            .iter()
            .filter(|(b, _)| serves(b, speed_rpm, load_nm, bins.unwrap_or(b.bins), c))
            .min_by(|x, y| distance(&x.0).total_cmp(&distance(&y.0)))
            .map(|(b, o)| (b, *o))
    }

    /// The stored baseline nearest to the operating point whether it serves it or not,
    /// among those with a null model (what a prediction there starts from,
    /// `crate::predicted`): relative speed distance plus relative load distance.
    pub fn nearest(&self, speed_rpm: f64, load_nm: f64) -> Option<&Baseline> {
        let distance = |b: &Baseline| {
            ((b.speed_rpm - speed_rpm) / speed_rpm.max(1.0)).abs()
                + ((b.load_nm - load_nm) / load_nm.abs().max(1.0)).abs()
        };
        self.list
            .iter()
            .map(|(b, _)| b)
            .filter(|b| b.null.is_some())
            .min_by(|x, y| distance(x).total_cmp(&distance(y)))
    }

    /// Adds a newly learnt baseline. One for the same point (one that [`serves`] it) is
    /// replaced; past [`MAX_BASELINES`] the oldest goes.
    pub fn insert(&mut self, b: Baseline, c: &DetectorConfig) {
        self.list
            .retain(|(old, _)| !serves(old, b.speed_rpm, b.load_nm, b.bins, c));
        self.list.push((b, Origin::Learnt));
        if self.list.len() > MAX_BASELINES {
            self.list.remove(0);
        }
    }

    /// The strongest evidence of a crack learnt as healthy among the pairs of stored
    /// baselines at `r`'s speed that differ in load ([`cross_load::compare`] with `r`'s
    /// crack signature, which is the signature at that speed); None when no pair can be
    /// compared.
    pub fn cross_load(&self, r: &Reference) -> Option<CrossLoad> {
        let mut best: Option<CrossLoad> = None;
        let near = |b: &Baseline| {
            (b.speed_rpm - r.speed_rpm).abs() <= cross_load::MAX_SPEED_MISMATCH * r.speed_rpm.abs()
        };
        let at_speed: Vec<&Baseline> = self
            .list
            .iter()
            .map(|(b, _)| b)
            .filter(|b| near(b))
            .collect();
        for (i, a) in at_speed.iter().enumerate() {
            for b in &at_speed[i + 1..] {
                if let Some(e) = cross_load::compare(a, b, r)
                    && best.is_none_or(|x| e.z > x.z)
                {
                    best = Some(e);
                }
            }
        }
        best
    }

    /// The operating points stored, (rpm, N·m), oldest first.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.list
            .iter()
            .map(|(b, _)| (b.speed_rpm, b.load_nm))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::{MeanSd, Template};

    fn at(speed_rpm: f64, load_nm: f64, mark: f64) -> Baseline {
        let m = MeanSd {
            mean: mark,
            sd: 1.0,
        };
        Baseline {
            speed_rpm,
            load_nm,
            bins: 8,
            template: Template {
                coef: vec![[vec![mark; 8], vec![0.0; 8], vec![0.0; 8]]],
                scale: 1.0,
            },
            peak_fast: m,
            peak_slow: m,
            power_fast: m,
            power_slow: m,
            matched_fast: m,
            matched_slow: m,
            matched_lag_fast: m,
            matched_lag_slow: m,
            matched_weights: vec![],
            rms: m,
            kurtosis: m,
            residual_rms: m,
            residual_kurtosis: m,
            classic_variance: mark,
            null: None,
            null_lag_sigma: Vec::new(),
            learnt_unix_s: None,
        }
    }

    fn cfg() -> DetectorConfig {
        crate::monitor::tests::embedded_settings()
    }

    /// 2 % speed and 15 % load tolerances: a baseline serves within 1 % and 7.5 %.
    #[test]
    fn nearest_serving_point_is_chosen() {
        let c = cfg();
        assert_eq!((c.speed_tolerance_pct, c.load_tolerance_pct), (2.0, 15.0));
        let mut l = Baselines::default();
        l.insert(at(1000.0, 50.0, 1.0), &c);
        l.insert(at(1100.0, 50.0, 2.0), &c);
        l.insert(at(1004.0, 50.0, 3.0), &c); // 0.4 % from the first: replaces it
        assert_eq!(l.points(), vec![(1100.0, 50.0), (1004.0, 50.0)]);
        let mark = |s, ld| {
            l.for_point(s, ld, Some(8), &c)
                .map(|(b, _)| b.classic_variance)
        };
        assert_eq!(mark(1001.0, 50.0), Some(3.0));
        assert_eq!(mark(1098.0, 51.0), Some(2.0));
        assert_eq!(mark(1050.0, 50.0), None, "between the points: learn");
        assert_eq!(mark(1004.0, 60.0), None, "load 20 % off");
        assert!(
            l.for_point(1004.0, 50.0, Some(16), &c).is_none(),
            "other resolution"
        );
    }

    #[test]
    fn oldest_goes_past_the_limit() {
        let c = cfg();
        let mut l = Baselines::default();
        for i in 0..MAX_BASELINES + 3 {
            l.insert(at(500.0 + 20.0 * i as f64, 50.0, i as f64), &c);
        }
        assert_eq!(l.len(), MAX_BASELINES);
        assert_eq!(l.points()[0].0, 560.0);
    }

    /// Written and read back whole; a text without a version and a bare baseline (the
    /// earlier formats) read; a newer version and anything else are refused, named.
    #[test]
    fn text_round_trip_and_old_formats() {
        let c = cfg();
        let mut l = Baselines::default();
        l.insert(at(1000.0, 50.0, 1.0), &c);
        l.insert(at(1200.0, 70.0, 2.0), &c);
        let text = l.to_json().unwrap();
        assert!(
            text.starts_with("{\"format_version\":1,"),
            "{}",
            &text[..40]
        );
        let back = Baselines::from_json(&text).unwrap();
        assert_eq!(back.points(), l.points());
        let (b, o) = back.for_point(1200.0, 70.0, None, &c).unwrap();
        assert_eq!((b.classic_variance, o), (2.0, Origin::File));
        let unversioned = text.replacen("\"format_version\":1,", "", 1);
        assert_eq!(
            Baselines::from_json(&unversioned).unwrap().points(),
            l.points()
        );
        let bare = serde_json::to_string(&at(900.0, 40.0, 5.0)).unwrap();
        assert_eq!(
            Baselines::from_json(&bare).unwrap().points(),
            vec![(900.0, 40.0)]
        );
        let newer = text.replacen("\"format_version\":1,", "\"format_version\":2,", 1);
        let e = Baselines::from_json(&newer).unwrap_err();
        assert!(e.contains("format_version 2"), "{e}");
        let e = Baselines::from_json("{\"baselines\": 3}").unwrap_err();
        assert!(e.starts_with("not a baseline file"), "{e}");
    }
}
