//! `gearctl replay FILE --machine M`: a recording published as a machine's frames
//! (iceoryx2, the simulator's wire format), paced like the simulator, so that a live
//! detector judges it. The file is read and checked whole first: a bad one publishes
//! nothing. Frames are cut as `gearctl analyze` cuts them (1024 samples, the angles at
//! each frame's first sample, the speed over the frame); the payload has the model's
//! channel layout, the recording's channels at the places their names give and the
//! judged one at the model's channel it stands for (channels the recording lacks are
//! zero). The replay waits for a subscriber (the detector) before its first frame.
//! SIGINT/SIGTERM stop it between frames.

use crate::recording_args::{Opened, RecordingArgs};
use anyhow::{Result, bail};
use gearwatch::analyze;
use gearwatch::config::Config;
use gearwatch::detect::offline::FRAME;
use gearwatch::ipc::{self, FORMAT_VERSION, FrameHeader, publish::FramePublisher};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct ReplayArgs {
    #[command(flatten)]
    input: RecordingArgs,
    /// Gearbox configuration (the channel layout, the machine name).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine whose frames to publish [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Speed factor against real time (1 = the recording's own pace), or `max`.
    #[arg(long, default_value = "1")]
    pace: String,
    /// Wait this long for a subscriber before the first frame (s); 0: do not wait.
    #[arg(long, default_value_t = 30.0)]
    wait_s: f64,
}

pub fn run(a: ReplayArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let machine = cfg
        .machine_name(a.machine.as_deref())
        .map_err(anyhow::Error::msg)?;
    let pace: Option<f64> = match a.pace.as_str() {
        "max" => None,
        p => match p.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => Some(f),
            _ => bail!("--pace {p:?}: a factor > 0 or max"),
        },
    };
    let Opened {
        rec,
        track,
        channel,
        model_channel,
        load_nm,
    } = a.input.open(&cfg)?;
    let names = cfg.channel_names();
    // Where each model channel's samples come from (None: the recording lacks it).
    let source: Vec<Option<usize>> = (0..names.len())
        .map(|k| {
            if k == model_channel {
                return Some(channel);
            }
            rec.channels.iter().position(|c| c.name == names[k])
        })
        .collect();
    let stop = gearwatch::daemon::Signals::install_stop()?;
    let node = ipc::node(&format!("gearctl-replay-{}", std::process::id()))?;
    let publisher = FramePublisher::new(&node, &machine, names.len(), FRAME)?;
    let t0 = Instant::now();
    while a.wait_s > 0.0 && publisher.subscribers() == 0 && !stop.load(Ordering::Relaxed) {
        if t0.elapsed().as_secs_f64() > a.wait_s {
            bail!(
                "no subscriber to machine {machine:?}'s frames within {} s (is gearwatch-detect running with --machine {machine}?)",
                a.wait_s
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let fs = rec.sample_rate_hz;
    let frame_s = FRAME as f64 / fs;
    let frames = track.driving.len() / FRAME;
    let start = Instant::now();
    let mut sent = 0u64;
    for (k, c) in analyze::frames(&rec, &track).enumerate() {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let at = c.start;
        let header = FrameHeader {
            version: FORMAT_VERSION,
            channels: names.len() as u32,
            samples: FRAME as u32,
            measurement_channel: model_channel as u32,
            sequence: k as u64,
            first_sample: c.first_sample,
            sample_rate_hz: fs,
            send_time_ns: 0,
            speed_rpm: c.speed_rpm,
            load_nm,
            angle_driving_rad: c.angles[0],
            angle_driven_rad: c.angles[1],
            crack_state_id: 0,
            crack_since_sample: 0,
            ..Default::default()
        };
        publisher.publish(header, |j| {
            let (c, s) = (j / FRAME, j % FRAME);
            source[c].map_or(0.0, |r| rec.channels[r].values[at + s] as f32)
        })?;
        sent += 1;
        if let Some(p) = pace {
            let due = start + Duration::from_secs_f64(sent as f64 * frame_s / p);
            while !stop.load(Ordering::Relaxed) {
                let now = Instant::now();
                if now >= due {
                    break;
                }
                std::thread::sleep((due - now).min(Duration::from_millis(10)));
            }
        }
    }
    eprintln!(
        "replayed {sent} of {frames} frames ({:.1} s of signal) from {} as machine {machine} in {:.1} s",
        sent as f64 * frame_s,
        a.input.file.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
