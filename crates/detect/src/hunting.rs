//! Which revolution of the hunting cycle the driven gear is in, when the angles do not
//! say: frames whose angles come from the driven shaft's key phasor alone
//! (`FrameIn::hunting_known` false) count its turns from an arbitrary one.
//!
//! The per-revolution template has one slot per revolution of the hunting cycle (L =
//! z_driving / gcd revolutions of the driven gear, after which the same teeth mesh
//! again): the driving gear's teeth meet the driven one's in another order in each, and
//! the template holds what the driving teeth's own errors add there. A count off by k
//! revolutions puts every revolution against the wrong slot. So after each interruption
//! of such a stream (and at its start) the first revolutions are not judged but scored
//! against every slot offset: the misfit Σ(r − template)² of the model residual r is
//! summed per offset, and the least is kept once it is clearly the least
//! ([`EARLY_RATIO`]), else after [`SEARCH_CYCLES`] hunting cycles.
//! A judge without a template yet (still learning one) scores nothing: its learning
//! takes the count as it comes, which is consistent while the stream runs on.

/// Hunting cycles of revolutions scored at most before the offset is chosen: each
/// offset is then compared over every slot this many times.
pub const SEARCH_CYCLES: usize = 1;

/// The search ends early, after at least [`EARLY_REVOLUTIONS`], once the least summed
/// misfit is at most this fraction of the runner-up's: every revolution scores every
/// offset, and a wrong slot adds the two slots' difference on top of the noise both
/// share (at 26 dB the right offset's misfit was 2-3 % of the runner-up's,
/// `tests/key_phasor.rs`; more noise raises the ratio toward 1, and then the whole
/// cycle is scored).
pub const EARLY_RATIO: f64 = 0.25;

/// Revolutions scored at least before an early end.
pub const EARLY_REVOLUTIONS: usize = 4;

/// The offset added to the revolution count, and the search for it.
#[derive(Debug, Clone, Default)]
pub struct HuntingPhase {
    /// Revolutions to add to the counted index (0..L once found).
    pub offset: i64,
    /// Misfit per candidate offset and revolutions scored, while searching.
    search: Option<(Vec<f64>, usize)>,
    /// The last choice: (offset, its misfit over the runner-up's, revolutions scored),
    /// for the log.
    pub last: Option<(i64, f64, usize)>,
}

/// What to do with a revolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Judge it, at the counted index plus [`HuntingPhase::offset`].
    Judge,
    /// Scored for the search; not judged.
    Scored,
}

impl HuntingPhase {
    /// A phase to be found from the next revolutions.
    pub fn searching() -> Self {
        Self {
            search: Some((Vec::new(), 0)),
            ..Default::default()
        }
    }

    /// After an interruption the count may have started again: search again.
    pub fn search_again(&mut self) {
        self.search = Some((Vec::new(), 0));
    }

    /// True while the offset is being searched for.
    pub fn is_searching(&self) -> bool {
        self.search.is_some()
    }

    /// One revolution: `misfit` scores it against every offset 0..L into its argument
    /// (false: no template to score against). `hunting`: L.
    pub fn step(
        &mut self,
        hunting: usize,
        misfit: impl FnOnce(&mut Vec<f64>) -> bool,
        work: &mut Vec<f64>,
    ) -> Step {
        let Some((sum, n)) = self.search.as_mut() else {
            return Step::Judge;
        };
        if !misfit(work) || work.len() != hunting {
            // Nothing to match: the count as it comes (offset 0 from here on).
            self.offset = 0;
            self.search = None;
            return Step::Judge;
        }
        if sum.len() != hunting {
            sum.clear();
            sum.resize(hunting, 0.0);
        }
        sum.iter_mut().zip(work.iter()).for_each(|(s, w)| *s += w);
        *n += 1;
        let (best, runner) = best_two(sum);
        let clear = *n >= EARLY_REVOLUTIONS && sum[best] <= EARLY_RATIO * sum[runner];
        if clear || *n >= SEARCH_CYCLES * hunting {
            self.offset = best as i64;
            self.last = Some((best as i64, sum[best] / sum[runner].max(1e-300), *n));
            self.search = None;
        }
        Step::Scored
    }
}

/// Indices of the least and the second least value (one scan, nothing allocated: it
/// runs every scored revolution). The same index twice for a single value.
fn best_two(v: &[f64]) -> (usize, usize) {
    let (mut best, mut runner) = (0, None::<usize>);
    for i in 1..v.len() {
        if v[i] < v[best] {
            runner = Some(best);
            best = i;
        } else if runner.is_none_or(|r| v[i] < v[r]) {
            runner = Some(i);
        }
    }
    (best, runner.unwrap_or(best))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search scores SEARCH_CYCLES·L revolutions, then keeps the offset of least
    /// summed misfit; a judge with nothing to score against ends it at offset 0; a new
    /// search starts over.
    #[test]
    fn the_least_misfit_offset_is_kept() {
        let l = 5;
        let mut h = HuntingPhase::searching();
        let mut work = Vec::new();
        for i in 0..SEARCH_CYCLES * l {
            let step = h.step(
                l,
                |w| {
                    // Offset 3 fits best on the sum, not on every revolution.
                    w.clear();
                    w.extend((0..l).map(|o| {
                        let base = if o == 3 { 1.0 } else { 2.0 };
                        base + if i % 2 == 0 && o == 1 { -1.5 } else { 0.0 }
                    }));
                    true
                },
                &mut work,
            );
            assert_eq!(step, Step::Scored);
        }
        assert!(!h.is_searching());
        assert_eq!(h.offset, 3);
        let (o, ratio, revs) = h.last.unwrap();
        assert_eq!((o, revs), (3, SEARCH_CYCLES * l));
        // Offset 3 sums n, offset 1 sums 2n − 1.5 per even revolution.
        let n = (SEARCH_CYCLES * l) as f64;
        let evens = (SEARCH_CYCLES * l).div_ceil(2) as f64;
        assert!(
            (ratio - n / (2.0 * n - 1.5 * evens)).abs() < 1e-12,
            "{ratio}"
        );
        assert_eq!(h.step(l, |_| unreachable!(), &mut work), Step::Judge);
        h.search_again();
        assert!(h.is_searching());
        assert_eq!(h.step(l, |_| false, &mut work), Step::Judge);
        assert_eq!(h.offset, 0);
        assert!(!h.is_searching());
        // A clear winner ends the search after EARLY_REVOLUTIONS.
        let mut h = HuntingPhase::searching();
        let mut steps = 0;
        while h.is_searching() {
            h.step(
                l,
                |w| {
                    w.clear();
                    w.extend((0..l).map(|o| if o == 2 { 0.1 } else { 1.0 }));
                    true
                },
                &mut work,
            );
            steps += 1;
        }
        assert_eq!((steps, h.offset), (EARLY_REVOLUTIONS, 2));
    }
}
