//! WAV recordings (what a sound card or many DAQ front ends write): one acceleration
//! channel per WAV channel, named `ch0`, `ch1`, … like plain `.npy` channels, at the
//! header's sample rate, read with `hound`.
//!
//! Scale: integer PCM holds fractions of full scale, so it needs the acceleration of a
//! full-scale sample (`full_scale_m_s2`: sample / 2^(bits−1) × full scale); without it the
//! file is refused rather than judged in the wrong units. Float WAV holds the values
//! themselves (m/s²), multiplied by `full_scale_m_s2` when one is given.

use std::path::Path;

/// What is wrong with the file (the caller names the file).
type WavError = String;

/// A WAV file's columns: their names (`ch0`, …), their samples (m/s²), and the rate (Hz).
#[derive(Debug)]
pub(crate) struct WavColumns {
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
    pub sample_rate_hz: f64,
}

/// Reads a WAV file's channels (see the module's comment for the scale).
pub(crate) fn read_wav(
    path: &Path,
    sample_rate_hz: Option<f64>,
    full_scale_m_s2: Option<f64>,
) -> Result<WavColumns, WavError> {
    if let Some(s) = full_scale_m_s2
        && !(s.is_finite() && s > 0.0)
    {
        return Err(format!("full scale {s} m/s²: must be > 0"));
    }
    let mut r = hound::WavReader::open(path).map_err(|e| format!("not a WAV file: {e}"))?;
    let spec = r.spec();
    let fs = f64::from(spec.sample_rate);
    if let Some(given) = sample_rate_hz
        && (given - fs).abs() > 1e-9 * fs
    {
        return Err(format!(
            "the WAV header says {fs} Hz; --sample-rate-hz {given} disagrees"
        ));
    }
    let nch = usize::from(spec.channels);
    if nch == 0 {
        return Err("no channel in the WAV header".into());
    }
    let scale = match spec.sample_format {
        hound::SampleFormat::Int => {
            let Some(s) = full_scale_m_s2 else {
                return Err(format!(
                    "{}-bit integer PCM holds fractions of full scale: give --full-scale-m-s2 (the acceleration of a full-scale sample)",
                    spec.bits_per_sample
                ));
            };
            s / f64::from(1u32 << (spec.bits_per_sample.clamp(1, 32) - 1))
        }
        hound::SampleFormat::Float => full_scale_m_s2.unwrap_or(1.0),
    };
    let names: Vec<String> = (0..nch).map(|c| format!("ch{c}")).collect();
    let frames = r.duration() as usize;
    let mut cols = vec![Vec::with_capacity(frames); nch];
    let mut put = |i: usize, v: f64| -> Result<(), WavError> {
        let (row, c) = (i / nch + 1, i % nch);
        if !v.is_finite() {
            return Err(format!(
                "sample {row}, channel {:?}: {v} is not a finite number",
                names[c]
            ));
        }
        cols[c].push(v * scale);
        Ok(())
    };
    let read_err =
        |i: usize, e: hound::Error| format!("sample {}, channel ch{}: {e}", i / nch + 1, i % nch);
    match spec.sample_format {
        hound::SampleFormat::Int => {
            for (i, s) in r.samples::<i32>().enumerate() {
                put(i, f64::from(s.map_err(|e| read_err(i, e))?))?;
            }
        }
        hound::SampleFormat::Float => {
            for (i, s) in r.samples::<f32>().enumerate() {
                put(i, f64::from(s.map_err(|e| read_err(i, e))?))?;
            }
        }
    }
    if cols.iter().any(|c| c.len() != cols[0].len()) {
        return Err("the last sample frame is incomplete".into());
    }
    Ok(WavColumns {
        names,
        cols,
        sample_rate_hz: fs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(path: &Path, spec: hound::WavSpec, samples: &[f64]) {
        let mut w = hound::WavWriter::create(path, spec).unwrap();
        for &s in samples {
            match spec.sample_format {
                hound::SampleFormat::Float => w.write_sample(s as f32).unwrap(),
                hound::SampleFormat::Int => w.write_sample(s as i32).unwrap(),
            }
        }
        w.finalize().unwrap();
    }

    fn spec(channels: u16, bits: u16, format: hound::SampleFormat) -> hound::WavSpec {
        hound::WavSpec {
            channels,
            sample_rate: 10_000,
            bits_per_sample: bits,
            sample_format: format,
        }
    }

    fn tmp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("gw-wav-{}-{name}.wav", std::process::id()))
    }

    #[test]
    fn float_channels_deinterleave_at_the_header_rate() {
        let p = tmp("float");
        write(
            &p,
            spec(2, 32, hound::SampleFormat::Float),
            &[1.0, -2.0, 3.5, 4.0, 0.25, -0.5],
        );
        let w = read_wav(&p, None, None).unwrap();
        assert_eq!(w.names, ["ch0", "ch1"]);
        assert_eq!(w.cols, vec![vec![1.0, 3.5, 0.25], vec![-2.0, 4.0, -0.5]]);
        assert_eq!(w.sample_rate_hz, 10_000.0);
        let w = read_wav(&p, Some(10_000.0), Some(2.0)).unwrap();
        assert_eq!(w.cols[1], [-4.0, 8.0, -1.0]);
        let e = read_wav(&p, Some(20_000.0), None).unwrap_err();
        assert!(e.contains("10000 Hz") && e.contains("20000"), "{e}");
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn integer_pcm_needs_its_full_scale_and_is_scaled_by_it() {
        let p = tmp("int16");
        write(
            &p,
            spec(1, 16, hound::SampleFormat::Int),
            &[16384.0, -32768.0, 0.0],
        );
        let e = read_wav(&p, None, None).unwrap_err();
        assert!(
            e.contains("--full-scale-m-s2") && e.contains("16-bit"),
            "{e}"
        );
        let w = read_wav(&p, None, Some(100.0)).unwrap();
        assert_eq!(w.cols[0], [50.0, -100.0, 0.0]);
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn a_nan_sample_and_a_file_that_is_not_wav_are_refused_by_name() {
        let p = tmp("nan");
        write(
            &p,
            spec(2, 32, hound::SampleFormat::Float),
            &[1.0, 2.0, 3.0, f64::NAN],
        );
        let e = read_wav(&p, None, None).unwrap_err();
        assert!(e.contains("sample 2, channel \"ch1\""), "{e}");
        std::fs::write(&p, b"RIFF nonsense").unwrap();
        let e = read_wav(&p, None, None).unwrap_err();
        assert!(e.contains("not a WAV file"), "{e}");
        let _ = std::fs::remove_file(&p);
    }
}
