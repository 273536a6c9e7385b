//! The model runs the healthy references are built from, shared for a while across the
//! process.
//!
//! A reference is built for one channel from about a hundred simulated runs (the depth
//! sweeps at the assumed geometry and the family's, the tooth-error interaction), and
//! a simulated run gives every channel at once. A detector that judges every channel of
//! a machine builds a reference per channel at the same operating point from the same
//! runs; simulating them once for all its channels instead of once per channel makes
//! its start (and every new operating point) about as short as one channel's. A run is
//! a pure function of the gearbox, the options and the length (no noise in the
//! references' options; the integrator's build is chosen once per process), so a kept
//! run is the run the asker would have made, bit for bit
//! (`tests/sim_runs.rs`).
//!
//! Runs are kept by what they were made from; a second asker of a run being made waits
//! for it. At most [`KEEP_RUNS`] are kept (about 0.2 MB each at the defaults), and a run
//! nobody asked for in [`KEEP_FOR`] is dropped at the next ask: the memory is held
//! while references are being built, not for the daemon's life.

use gearwatch_model::rotor::Gearbox;
use gearwatch_model::rotor::sim::{Block, SimError, SimOptions, Simulator};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Runs kept at most (a reference asks for about a hundred).
pub const KEEP_RUNS: usize = 160;

/// A run not asked for this long is dropped.
pub const KEEP_FOR: Duration = Duration::from_secs(60);

/// One simulated run: its samples, and the crack's loss of mesh stiffness (0 without
/// a crack).
#[derive(Debug)]
pub struct SimRun {
    pub block: Block,
    pub pair_loss: f64,
}

type Slot = Arc<Mutex<Option<Arc<SimRun>>>>;

struct Kept {
    key: String,
    slot: Slot,
    asked: Instant,
}

fn kept() -> &'static Mutex<Vec<Kept>> {
    static K: OnceLock<Mutex<Vec<Kept>>> = OnceLock::new();
    K.get_or_init(|| Mutex::new(Vec::new()))
}

/// The slot of the run `key` names (a new, empty one if none is kept); drops the runs
/// not asked for in [`KEEP_FOR`] and the oldest beyond [`KEEP_RUNS`].
fn slot(key: String) -> Slot {
    // A poisoned lock only means another thread panicked while holding it: the list
    // holds finished slots only, so it is still good to use.
    let mut k = kept().lock().unwrap_or_else(|e| e.into_inner());
    let now = Instant::now();
    k.retain(|e| now.duration_since(e.asked) < KEEP_FOR);
    if let Some(e) = k.iter_mut().find(|e| e.key == key) {
        e.asked = now;
        return Arc::clone(&e.slot);
    }
    let slot: Slot = Arc::default();
    k.push(Kept {
        key,
        slot: Arc::clone(&slot),
        asked: now,
    });
    if k.len() > KEEP_RUNS {
        // The least recently asked goes.
        if let Some(i) = (0..k.len()).min_by_key(|&i| k[i].asked) {
            k.remove(i);
        }
    }
    slot
}

/// `n` samples of the model run with `opts` on `gb`, made once and kept for a while
/// (see the module's text). A failed run is not kept: the next asker tries again.
pub fn run(gb: &Gearbox, opts: &SimOptions, n: usize) -> Result<Arc<SimRun>, SimError> {
    // Debug prints every number so that it reads back exactly: equal texts are equal
    // inputs.
    let slot = slot(format!("{n}|{opts:?}|{gb:?}"));
    let mut held = slot.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(r) = held.as_ref() {
        return Ok(Arc::clone(r));
    }
    let r = Arc::new(fresh(gb, opts, n)?);
    *held = Some(Arc::clone(&r));
    Ok(r)
}

/// The run made now, kept nowhere.
pub fn fresh(gb: &Gearbox, opts: &SimOptions, n: usize) -> Result<SimRun, SimError> {
    let mut s = Simulator::new(gb, opts)?;
    let mut block = Block::default();
    s.run(n, &mut block);
    Ok(SimRun {
        block,
        pair_loss: s.table().pair_loss(),
    })
}

/// Runs kept now.
pub fn kept_runs() -> usize {
    kept().lock().unwrap_or_else(|e| e.into_inner()).len()
}
