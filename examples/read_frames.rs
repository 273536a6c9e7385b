//! Reads a machine's gearwatch frames as another Rust program would: iceoryx2 0.10 directly
//! (no gearwatch helper on the path), with the one shared type it must agree on,
//! `gearwatch::ipc::FrameHeader` (type name `gearwatch::FrameHeader/2`). Prints one
//! line per frame: sequence, first sample, speed, both shaft angles and the measurement
//! channel's RMS; stops after `--frames N` frames (default 10) or after `--timeout-s S`
//! (default 30) without one.
//!
//! ```text
//! GEARWATCH_IOX_PREFIX=... cargo run --release --example read_frames -- --machine demo
//! ```
//!
//! What it must match (docs/interfaces.md, "Frames"): the service `gearwatch/<m>/accel`
//! under the installation's resource prefix, opened with the QoS every side uses (one
//! publisher, 16 subscribers, 16-frame buffers, no history, safe overflow), and the
//! frame's event service `gearwatch/<m>/accel-event` to sleep on. The element count of
//! a frame is the header's `channels × samples`.

use gearwatch::ipc::{FORMAT_VERSION, FrameHeader};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut machine = "demo".to_string();
    let mut frames = 10usize;
    let mut timeout = Duration::from_secs(30);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--machine" => machine = value()?,
            "--frames" => frames = value()?.parse()?,
            "--timeout-s" => timeout = Duration::from_secs_f64(value()?.parse()?),
            other => return Err(format!("unknown argument {other:?}").into()),
        }
    }

    // The resource prefix the daemons use (their --iox-prefix or GEARWATCH_IOX_PREFIX).
    let mut cfg = iceoryx2::config::Config::global_config().clone();
    if let Ok(p) = std::env::var("GEARWATCH_IOX_PREFIX") {
        cfg.global.prefix = p.as_str().try_into()?;
    }
    let node = NodeBuilder::new()
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let name: ServiceName = format!("gearwatch/{machine}/accel").as_str().try_into()?;
    let service = node
        .service_builder(&name)
        .publish_subscribe::<[f32]>()
        .user_header::<FrameHeader>()
        .max_publishers(1)
        .max_subscribers(16)
        .subscriber_max_buffer_size(16)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()?;
    let subscriber = service.subscriber_builder().buffer_size(16).create()?;
    let event: ServiceName = format!("gearwatch/{machine}/accel-event")
        .as_str()
        .try_into()?;
    let listener = node
        .service_builder(&event)
        .event()
        .open_or_create()?
        .listener_builder()
        .create()?;

    let (mut seen, mut last) = (0usize, Instant::now());
    while seen < frames {
        // Sleep until the writer notifies (or 100 ms), then drain the subscriber.
        listener.timed_wait(|_| {}, Duration::from_millis(100))?;
        while let Some(sample) = subscriber.receive()? {
            let h = *sample.user_header();
            if h.version != FORMAT_VERSION {
                return Err(format!(
                    "frame format {}, this reader knows {FORMAT_VERSION}",
                    h.version
                )
                .into());
            }
            let (n, ch) = (h.samples as usize, h.measurement_channel as usize);
            let payload = sample.payload();
            if payload.len() != h.channels as usize * n || ch >= h.channels as usize {
                return Err(format!(
                    "frame {}: {} values for {} channels x {n} samples (channel {ch})",
                    h.sequence,
                    payload.len(),
                    h.channels
                )
                .into());
            }
            let x = &payload[ch * n..(ch + 1) * n];
            let rms = (x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / n as f64).sqrt();
            println!(
                "frame {} sample {} fs {:.0} Hz speed {:.1} rpm angles {:.4} {:.4} rad rms {rms:.3} m/s2 ({} x {n})",
                h.sequence,
                h.first_sample,
                h.sample_rate_hz,
                h.speed_rpm,
                h.angle_driving_rad,
                h.angle_driven_rad,
                h.channels
            );
            seen += 1;
            last = Instant::now();
            if seen == frames {
                break;
            }
        }
        if last.elapsed() > timeout {
            return Err(format!("no frame from {machine:?} within {timeout:?}").into());
        }
    }
    Ok(())
}
