//! Recorded acceleration data read from files, and the shaft angles that go with it:
//! what `gearctl analyze` judges and `gearctl replay` publishes.
//!
//! Formats:
//! - what `gearctl record` writes: CSV with a header (`time_s`, `angle_driving_rad`,
//!   `angle_driven_rad`, then one `<channel>_m_s2` column per channel), or `.npy`
//!   (float64, rows × columns, the same columns without names);
//! - plain CSV (a header line optional; a `time_s` column optional) or `.npy` of
//!   acceleration channels, one column each, with the sample rate given
//!   (`sample_rate_hz`) when there is no time column. Given a sample rate, an `.npy` is
//!   read as plain channels;
//! - WAV, one acceleration channel per WAV channel, at the header's rate
//!   (`recording_wav.rs`: integer PCM with its full scale in m/s², or float).
//!
//! The angles come from the file's angle columns, from a tachometer channel
//! ([`gearwatch_detect::tach`]), or from a constant nominal speed. Every check names the
//! file and the row (1-based, header included) or the column that failed it; a file
//! that fails one is refused whole.

use gearwatch_detect::tach::{self, TachSpec};
use std::path::{Path, PathBuf};

/// What went wrong reading a recording; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {message}")]
    Bad { path: PathBuf, message: String },
}

fn bad(path: &Path, message: impl Into<String>) -> RecordingError {
    RecordingError::Bad {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// One named column of samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    pub values: Vec<f64>,
}

/// A recording as read: samples at a uniform rate, the shaft angles if the file has
/// them, and the channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub path: PathBuf,
    pub sample_rate_hz: f64,
    /// Index of the first sample (its time × the rate; 0 without a time column).
    pub first_sample: u64,
    /// Driving and driven shaft angles per sample (rad), when the file has them.
    pub angles: Option<[Vec<f64>; 2]>,
    pub channels: Vec<Channel>,
}

/// Where the shaft angles come from.
#[derive(Debug, Clone, PartialEq)]
pub enum AngleSource {
    /// The file's angle columns.
    Recorded,
    /// A tachometer channel on the driving shaft (`driven: false`) or the driven one.
    Tach {
        channel: String,
        spec: TachSpec,
        driven: bool,
    },
    /// A constant driving speed from the first sample on, at angle 0.
    Nominal { speed_rpm: f64 },
}

/// Angles for a stretch of a recording: sample `first + i` of the recording is at
/// `driving[i]`, `driven[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub first: usize,
    pub driving: Vec<f64>,
    pub driven: Vec<f64>,
    /// True when the angles tell which revolution of the hunting cycle the driven gear is
    /// in (the file's own angles); from a tachometer or a nominal speed they do not, and
    /// the monitor finds it by matching revolutions to its template.
    pub hunting_known: bool,
}

impl Recording {
    /// Reads `path` (`.csv` or `.npy`); `sample_rate_hz` for files without a time column.
    pub fn load(path: &Path, sample_rate_hz: Option<f64>) -> Result<Self, RecordingError> {
        Self::load_scaled(path, sample_rate_hz, None)
    }

    /// Reads `path` (`.csv`, `.npy` or `.wav`); `sample_rate_hz` for files without a
    /// time column (a WAV's header has its rate: a given one must agree);
    /// `full_scale_m_s2`, the acceleration of a full-scale sample, for a WAV only
    /// (required for integer PCM).
    pub fn load_scaled(
        path: &Path,
        sample_rate_hz: Option<f64>,
        full_scale_m_s2: Option<f64>,
    ) -> Result<Self, RecordingError> {
        if let Some(fs) = sample_rate_hz
            && !(fs.is_finite() && fs > 0.0)
        {
            return Err(bad(path, format!("sample rate {fs} Hz: must be > 0")));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if full_scale_m_s2.is_some() && ext.as_deref() != Some("wav") {
            return Err(bad(
                path,
                "a full scale (--full-scale-m-s2) applies to WAV files only",
            ));
        }
        let (names, cols, rate) = match ext.as_deref() {
            Some("csv") => {
                let (n, c) = read_csv(path)?;
                (n, c, sample_rate_hz)
            }
            Some("npy") => {
                let (n, c) = read_npy(path, sample_rate_hz.is_none())?;
                (n, c, sample_rate_hz)
            }
            Some("wav") => {
                let w = super::recording_wav::read_wav(path, sample_rate_hz, full_scale_m_s2)
                    .map_err(|m| bad(path, m))?;
                (w.names, w.cols, Some(w.sample_rate_hz))
            }
            _ => {
                return Err(bad(
                    path,
                    "unknown format: the name must end in .csv, .npy or .wav",
                ));
            }
        };
        Self::from_columns(path, names, cols, rate)
    }

    /// A recording from named columns (`cols[c]` is column c); checks what `load` does.
    pub fn from_columns(
        path: &Path,
        names: Vec<String>,
        mut cols: Vec<Vec<f64>>,
        sample_rate_hz: Option<f64>,
    ) -> Result<Self, RecordingError> {
        let rows = cols.first().map_or(0, Vec::len);
        if rows < 2 {
            return Err(bad(
                path,
                format!("{rows} rows of samples: need at least 2"),
            ));
        }
        let find = |n: &str| names.iter().position(|x| x == n);
        let take = |i: usize, cols: &mut Vec<Vec<f64>>| std::mem::take(&mut cols[i]);
        let (time, angles) = (
            find("time_s"),
            (find("angle_driving_rad"), find("angle_driven_rad")),
        );
        let (fs, first_sample) = match (time, sample_rate_hz) {
            (Some(t), _) => {
                let t = take(t, &mut cols);
                let fs = rate_of(path, &t)?;
                (fs, (t[0] * fs).round().max(0.0) as u64)
            }
            (None, Some(fs)) => (fs, 0),
            (None, None) => {
                return Err(bad(
                    path,
                    "no time_s column: give the sample rate (--sample-rate-hz)",
                ));
            }
        };
        let angles = match angles {
            (Some(a), Some(b)) => Some([take(a, &mut cols), take(b, &mut cols)]),
            (None, None) => None,
            _ => {
                return Err(bad(
                    path,
                    "one angle column without the other: need both angle_driving_rad and angle_driven_rad",
                ));
            }
        };
        let used = [
            Some("time_s"),
            Some("angle_driving_rad"),
            Some("angle_driven_rad"),
        ];
        let channels: Vec<Channel> = names
            .into_iter()
            .zip(cols)
            .filter(|(n, _)| !used.contains(&Some(n.as_str())))
            .map(|(n, values)| Channel {
                name: n.strip_suffix("_m_s2").unwrap_or(&n).to_string(),
                values,
            })
            .collect();
        if channels.is_empty() {
            return Err(bad(path, "no acceleration channel"));
        }
        Ok(Self {
            path: path.to_path_buf(),
            sample_rate_hz: fs,
            first_sample,
            angles,
            channels,
        })
    }

    /// Samples per channel.
    pub fn len(&self) -> usize {
        self.channels[0].values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The channel called `name` (with or without the `_m_s2` suffix).
    pub fn channel(&self, name: &str) -> Result<&Channel, RecordingError> {
        let want = name.strip_suffix("_m_s2").unwrap_or(name);
        self.channels
            .iter()
            .find(|c| c.name == want)
            .ok_or_else(|| {
                let have: Vec<&str> = self.channels.iter().map(|c| c.name.as_str()).collect();
                bad(
                    &self.path,
                    format!("no channel {name:?}; the channels are {}", have.join(", ")),
                )
            })
    }

    /// The shaft angles from `source`; `teeth` = [driving, driven].
    pub fn track(&self, source: &AngleSource, teeth: [u32; 2]) -> Result<Track, RecordingError> {
        let ratio = teeth[0] as f64 / teeth[1] as f64;
        match source {
            AngleSource::Recorded => {
                let [a, b] = self.angles.as_ref().ok_or_else(|| {
                    bad(
                        &self.path,
                        "no angle columns: give a tachometer channel (--tach-channel) or a nominal speed (--speed-rpm)",
                    )
                })?;
                for (g, v) in [a, b].iter().enumerate() {
                    if let Some(i) = (1..v.len()).find(|&i| v[i] < v[i - 1] || !v[i].is_finite()) {
                        let col = ["angle_driving_rad", "angle_driven_rad"][g];
                        return Err(bad(
                            &self.path,
                            format!("{col} falls at data row {}: the angles must grow", i + 1),
                        ));
                    }
                }
                Ok(Track {
                    first: 0,
                    driving: a.clone(),
                    driven: b.clone(),
                    hunting_known: true,
                })
            }
            AngleSource::Tach {
                channel,
                spec,
                driven,
            } => {
                let c = self.channel(channel)?;
                let t = tach::angles(&c.values, spec)
                    .map_err(|e| bad(&self.path, format!("tachometer channel {channel:?}: {e}")))?;
                let other: Vec<f64> = t
                    .angle
                    .iter()
                    .map(|a| if *driven { a / ratio } else { a * ratio })
                    .collect();
                let (driving, driven) = if *driven {
                    (other, t.angle)
                } else {
                    (t.angle, other)
                };
                Ok(Track {
                    first: t.first,
                    driving,
                    driven,
                    hunting_known: false,
                })
            }
            AngleSource::Nominal { speed_rpm } => {
                if !(speed_rpm.is_finite() && *speed_rpm > 0.0) {
                    return Err(bad(
                        &self.path,
                        format!("speed {speed_rpm} rpm: must be > 0"),
                    ));
                }
                let w = speed_rpm * std::f64::consts::TAU / 60.0 / self.sample_rate_hz;
                let driving: Vec<f64> = (0..self.len()).map(|i| w * i as f64).collect();
                let driven = driving.iter().map(|a| a * ratio).collect();
                Ok(Track {
                    first: 0,
                    driving,
                    driven,
                    hunting_known: false,
                })
            }
        }
    }
}

/// The sample rate of a time column; the times must rise uniformly (within 1 % of the
/// median step, as a sample clock does).
fn rate_of(path: &Path, t: &[f64]) -> Result<f64, RecordingError> {
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if let Some(i) = steps.iter().position(|d| *d <= 0.0 || d.is_nan()) {
        return Err(bad(
            path,
            format!(
                "time_s does not rise at data row {} ({} after {})",
                i + 2,
                t[i + 1],
                t[i]
            ),
        ));
    }
    let mut sorted = steps.clone();
    sorted.sort_by(f64::total_cmp);
    let dt = sorted[sorted.len() / 2];
    if let Some(i) = steps.iter_mut().position(|d| (*d - dt).abs() > 0.01 * dt) {
        return Err(bad(
            path,
            format!(
                "time_s steps by {} s at data row {}, not the {dt} s of the rest: samples missing or the clock jumped",
                steps[i],
                i + 2
            ),
        ));
    }
    Ok(1.0 / dt)
}

/// Columns of a CSV file; a first line that does not parse as numbers is the header.
fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), RecordingError> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, first)) = lines.next() else {
        return Err(bad(path, "empty file"));
    };
    let fields: Vec<&str> = first.split(',').map(str::trim).collect();
    let header = fields.iter().any(|f| f.parse::<f64>().is_err());
    let names: Vec<String> = if header {
        fields.iter().map(|s| s.to_string()).collect()
    } else {
        (0..fields.len()).map(|c| format!("ch{c}")).collect()
    };
    let mut cols = vec![Vec::new(); names.len()];
    let mut push = |row: usize, line: &str| -> Result<(), RecordingError> {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(bad(
                path,
                format!(
                    "row {row} has {} fields, the header {}",
                    fields.len(),
                    names.len()
                ),
            ));
        }
        for (c, f) in fields.iter().enumerate() {
            let v: f64 = f.parse().map_err(|_| {
                bad(
                    path,
                    format!("row {row}, column {:?}: {f:?} is not a number", names[c]),
                )
            })?;
            if !v.is_finite() {
                return Err(bad(
                    path,
                    format!(
                        "row {row}, column {:?}: {v} is not a finite number",
                        names[c]
                    ),
                ));
            }
            cols[c].push(v);
        }
        Ok(())
    };
    if !header {
        push(1, first)?;
    }
    for (i, line) in lines {
        push(i + 1, line)?;
    }
    Ok((names, cols))
}

/// Columns of a 2-D `.npy` (float64 or float32, C or Fortran order). `record_layout`:
/// the columns of `gearctl record` (time, both angles, channels), else all channels.
fn read_npy(
    path: &Path,
    record_layout: bool,
) -> Result<(Vec<String>, Vec<Vec<f64>>), RecordingError> {
    let bytes = std::fs::read(path).map_err(|e| bad(path, e.to_string()))?;
    let npy =
        npyz::NpyFile::new(&bytes[..]).map_err(|e| bad(path, format!("not a .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    let fortran = npy.order() == npyz::Order::Fortran;
    let (rows, ncols) = match shape[..] {
        [r, c] => (r as usize, c as usize),
        [r] => (r as usize, 1),
        _ => {
            return Err(bad(
                path,
                format!("shape {shape:?}: need rows × columns (2-D)"),
            ));
        }
    };
    let values: Vec<f64> = match npy.dtype() {
        npyz::DType::Plain(t) if t.size_field() == 8 => npy
            .into_vec::<f64>()
            .map_err(|e| bad(path, format!("reading float64 data: {e}")))?,
        npyz::DType::Plain(t) if t.size_field() == 4 => npy
            .into_vec::<f32>()
            .map_err(|e| bad(path, format!("reading float32 data: {e}")))?
            .into_iter()
            .map(f64::from)
            .collect(),
        d => {
            return Err(bad(
                path,
                format!("dtype {}: need float64 or float32", d.descr()),
            ));
        }
    };
    let at = |r: usize, c: usize| {
        if fortran {
            values[c * rows + r]
        } else {
            values[r * ncols + c]
        }
    };
    let names: Vec<String> = if record_layout {
        if ncols < 4 {
            return Err(bad(
                path,
                format!(
                    "{ncols} columns: a gearctl recording has time, two angles and at least one channel (for plain channels give --sample-rate-hz)"
                ),
            ));
        }
        ["time_s", "angle_driving_rad", "angle_driven_rad"]
            .iter()
            .map(|s| s.to_string())
            .chain((0..ncols - 3).map(|c| format!("ch{c}")))
            .collect()
    } else {
        (0..ncols).map(|c| format!("ch{c}")).collect()
    };
    let mut cols = vec![Vec::with_capacity(rows); ncols];
    for r in 0..rows {
        for (c, col) in cols.iter_mut().enumerate() {
            let v = at(r, c);
            if !v.is_finite() {
                return Err(bad(
                    path,
                    format!(
                        "row {}, column {:?}: {v} is not a finite number",
                        r + 1,
                        names[c]
                    ),
                ));
            }
            col.push(v);
        }
    }
    Ok((names, cols))
}
