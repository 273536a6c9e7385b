//! Tests of the fair model-free judges on synthetic revolutions: a gear signal with a
//! per-revolution pattern of the mating gear over a hunting cycle, white noise, and a
//! local change.

use super::*;
use rand_distr::{Distribution, Normal};

const BINS: usize = 256;
const TEETH: u32 = 20;
const HUNTING: usize = 3;

/// Revolution `i`: mesh harmonics, a shaft order, a pattern that repeats every
/// `HUNTING` revolutions (the mating gear), a fixed per-tooth error, noise σ 0.3, and
/// `bump` on six bins near one tooth.
fn revolution(i: i64, rng: &mut ChaCha8Rng, bump: f64) -> Revolution {
    let n = Normal::new(0.0, 0.3).unwrap();
    let slot = (i as usize) % HUNTING;
    let x = (0..BINS)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / BINS as f64;
            let local = if (100..106).contains(&k) { bump } else { 0.0 };
            let mate = 0.3 * ((7.0 + slot as f64) * a).sin();
            let tooth = if (40..44).contains(&k) { 0.2 } else { 0.0 };
            (TEETH as f64 * a).sin() + 0.2 * a.cos() + mate + tooth + n.sample(rng) + local
        })
        .collect();
    Revolution {
        index: i,
        signals: vec![x, vec![0.0; BINS]],
        samples: 600.0,
    }
}

fn judge(kind: Method, c: &DetectorConfig) -> TsaJudge {
    let signature: Vec<f64> = (0..BINS)
        .map(|k| if (100..106).contains(&k) { 1.0 } else { 0.0 })
        .collect();
    TsaJudge::from_parts(
        kind,
        Parts {
            bins: BINS,
            teeth: [15, TEETH],
            hunting: HUNTING,
            speed_rpm: 1000.0,
            max_order: BINS / 2 - 1,
            signature: &signature,
        },
        c,
    )
}

/// Runs `n` revolutions from `*i` and returns (judged, raised, peak decision ratio).
fn run(
    j: &mut TsaJudge,
    c: &DetectorConfig,
    rng: &mut ChaCha8Rng,
    i: &mut i64,
    n: usize,
    bump: f64,
) -> (usize, bool, f64) {
    let (mut judged, mut raised, mut peak) = (0, false, f64::NEG_INFINITY);
    for _ in 0..n {
        let o = j.revolution(&revolution(*i, rng, bump), 1e4, c, "t");
        *i += 1;
        if let Outcome::Judged(jd) = o {
            assert!(!jd.danger && jd.ind.estimated_depth_mm.is_none());
            assert_eq!(jd.persistence, [1, 1]);
            judged += 1;
            raised |= jd.exceed;
            peak = peak.max(jd.ind.sequential);
        }
    }
    (judged, raised, peak)
}

/// Each TSA judge learns for the model judge's two stages, fills its whole-cycle
/// averages, then judges: healthy revolutions stay below every setpoint (the decision
/// ratio under 1), a local bump of 1.5 on six bins raises ALERT.
#[test]
fn each_tsa_judge_learns_then_tells_a_local_change_from_the_null() {
    let c = crate::monitor::tests::embedded_settings();
    for kind in [Method::Classic, Method::ClassicMatched, Method::Ar] {
        let mut j = judge(kind, &c);
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut i = 0;
        while j.learning().is_some() {
            let o = j.revolution(&revolution(i, &mut rng, 0.0), 1e4, &c, "t");
            assert!(matches!(o, Outcome::Learning(_)));
            i += 1;
        }
        assert!(i as usize >= c.template_revolutions + c.stats_revolutions);
        let b = j.tsa_baseline().unwrap();
        assert_eq!(b.null.len(), names(kind).len());
        assert!(
            b.setpoint.iter().zip(&b.null).all(|(s, m)| *s > m.mean),
            "{kind}"
        );
        assert_eq!(kind == Method::Ar, b.ar.is_some());
        let (judged, raised, peak) = run(&mut j, &c, &mut rng, &mut i, 400, 0.0);
        assert!(judged > 200, "{kind}: {judged} judged");
        assert!(!raised && peak < 1.0, "{kind}: healthy peak ratio {peak}");
        let (_, raised, peak) = run(&mut j, &c, &mut rng, &mut i, 150, 1.5);
        assert!(
            raised && peak >= 1.0,
            "{kind}: bump not seen, peak ratio {peak}"
        );
    }
}

/// The setpoints follow the configured rate: a thousand times more false alarms per
/// year puts every setpoint lower; and the Gumbel extrapolation is conservative: no
/// setpoint lies below where a Gaussian tail would put it for its share of the rate
/// (6.0σ at 1 per year: p ≈ 1e-9 per decision for 8 statistics decided every hunting
/// cycle at 750 driven rpm), nor absurdly far (40σ).
#[test]
fn setpoints_follow_the_configured_rate() {
    let mut c = crate::monitor::tests::embedded_settings();
    let learn = |c: &DetectorConfig| {
        let mut j = judge(Method::Classic, c);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut i = 0;
        while j.learning().is_some() {
            j.revolution(&revolution(i, &mut rng, 0.0), 1e4, c, "t");
            i += 1;
        }
        (j.evaluations_per_year, j.tsa_baseline().unwrap().clone())
    };
    c.false_alarms_per_year = 1.0;
    let (per_year, strict) = learn(&c);
    c.false_alarms_per_year = 1000.0;
    let (_, loose) = learn(&c);
    let p = 1.0 / (per_year * names(Method::Classic).len() as f64);
    // 1 − Φ(z) = p by bisection.
    let (mut lo, mut hi) = (0.0f64, 12.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if 1.0 - crate::sequential::normal_cdf(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let gaussian = lo;
    assert!((5.9..6.1).contains(&gaussian), "{gaussian}");
    for k in 0..strict.null.len() {
        let z = strict.null[k].z(strict.setpoint[k]);
        assert!(
            strict.setpoint[k] > loose.setpoint[k] && z >= gaussian && z < 40.0,
            "{}: {} vs {} ({z} sigma)",
            names(Method::Classic)[k],
            strict.setpoint[k],
            loose.setpoint[k]
        );
    }
}

/// Against the healthy TSA the mating gear's and the tooth error's patterns are gone:
/// the deviation of a whole-cycle average from the baseline is noise of σ/√K only.
#[test]
fn the_healthy_tsa_holds_the_repeatable_pattern() {
    let c = crate::monitor::tests::embedded_settings();
    let mut j = judge(Method::Classic, &c);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut i = 0;
    while j.learning().is_some() {
        j.revolution(&revolution(i, &mut rng, 0.0), 1e4, &c, "t");
        i += 1;
    }
    let healthy = j.tsa_baseline().unwrap().healthy.clone();
    // The noise-free whole-cycle mean of the synthetic signal.
    let want: Vec<f64> = (0..BINS)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / BINS as f64;
            let mate = (0..HUNTING)
                .map(|s| 0.3 * ((7.0 + s as f64) * a).sin())
                .sum::<f64>()
                / HUNTING as f64;
            let tooth = if (40..44).contains(&k) { 0.2 } else { 0.0 };
            (TEETH as f64 * a).sin() + 0.2 * a.cos() + mate + tooth
        })
        .collect();
    let n = (i as usize / HUNTING * HUNTING) as f64;
    let rms = (healthy
        .iter()
        .zip(&want)
        .map(|(h, w)| (h - w).powi(2))
        .sum::<f64>()
        / BINS as f64)
        .sqrt();
    // σ/√N within 30 % (a 256-point RMS of it).
    let expect = 0.3 / n.sqrt();
    assert!((rms / expect - 1.0).abs() < 0.3, "{rms} vs {expect}");
}
