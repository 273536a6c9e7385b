//! What the model judge reports of a measured crack: its depth and the stiffness its
//! tooth has lost, each with a range, read from the reference's sweeps and allowing for
//! the cracked tooth's own errors ([`crate::tooth_gain`]).
//!
//! The steps: the cracked tooth (where the signature's peak lag fell on the clearest
//! reading within the near sweep, see the model judge) names the gains; the amplitudes
//! are divided by them, the signature's gain taken at the depth a first reading gives
//! (it moves as the crack deepens); the range's low end is read with the gains larger by
//! their error, its high end with them smaller.

use crate::reference::Reference;
use crate::tooth_gain::{self, Reading, ToothGains};

/// A crack's severity as read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Severity {
    /// Depth (m) at the assumed geometry, and the range over the family (m).
    pub depth: f64,
    pub depth_range: [f64; 2],
    /// Loss of the cracked tooth's mesh stiffness (0-1), and its range.
    pub loss: f64,
    pub loss_range: [f64; 2],
    /// The tooth the crack was placed on and the gain on the signature used (None
    /// without gains).
    pub tooth: Option<usize>,
    pub gain: Option<f64>,
}

/// Reads amplitude `a` (noise `sd`) on the signature. `gains`: per driven tooth (empty:
/// the ideal tooth's sweeps as they are) and `tooth`, the cracked one (None: no gains);
/// `deep`: measures the same average's amplitude on the deep signature (called only
/// when some reading passes a near sweep's end).
pub fn read(
    reference: &Reference,
    gains: &[ToothGains],
    tooth: Option<usize>,
    a: f64,
    sd: f64,
    deep: impl FnOnce() -> Option<f64>,
) -> Severity {
    let tooth = tooth.and_then(|t| gains.get(t).map(|g| (t, *g)));
    let known = tooth.is_some();
    // Which gain a range end is read with: None the point's, Some(larger).
    let moved = |g: f64, end: Option<bool>| match end {
        Some(larger) if known => tooth_gain::widened(g, larger),
        _ => g,
    };
    let pick = |t: Option<(usize, ToothGains)>, r: Reading| t.map_or(1.0, |t| t.1[r as usize]);
    let lowest = pick(tooth, Reading::Near).min(pick(tooth, Reading::Deep));
    let deep_raw = if reference.past_a_near_sweep((a + 2.0 * sd) / moved(lowest, Some(false))) {
        deep()
    } else {
        None
    };
    let g_deep = pick(tooth, Reading::Deep);
    let g = match (tooth, reference.interaction.as_ref()) {
        (Some((_, t)), Some(i)) => {
            let first = t[Reading::Near as usize];
            let q = reference.depth_estimate(a / first, deep_raw.map(|d| d / g_deep));
            i.near_gain_at(&t, q)
        }
        _ => 1.0,
    };
    let at = |end: Option<bool>| {
        let (k, kd) = (moved(g, end), moved(g_deep, end));
        (a / k, sd / k, deep_raw.map(|d| d / kd))
    };
    let (a0, _, d0) = at(None);
    let end = |larger: bool, loss: bool| {
        let (a, s, d) = at(Some(larger));
        let i = usize::from(!larger);
        if loss {
            reference.loss_range_with(a, s, d)[i]
        } else {
            reference.depth_range_with(a, s, d)[i]
        }
    };
    Severity {
        depth: reference.depth_estimate(a0, d0),
        depth_range: [end(true, false), end(false, false)],
        loss: reference.loss_estimate(a0, d0),
        loss_range: [end(true, true), end(false, true)],
        tooth: tooth.map(|t| t.0),
        gain: tooth.map(|_| g),
    }
}
