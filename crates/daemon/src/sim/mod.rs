//! The simulator daemon: runs the geared-rotor model continuously and publishes
//! acceleration frames on `gearwatch/<machine>/accel` (iceoryx2 shared memory, zero copy).
//!
//! Control (`gearwatch/<m>/control`): status, set/clear crack, set speed, set load, set
//! noise. Each change is checked at once (a rejected request changes nothing), prepared on
//! a [`Worker`] (stiffness table, noise σ at the new operating point) and switched in at a
//! frame boundary; the reply says from which sample it applies. SIGHUP reloads the
//! config's runtime-changeable values (operating speed and load, simulation.noise_snr_db);
//! a bad file is refused and logged, and the daemon keeps its old config.
//!
//! Every two seconds it checks that its services still exist; services removed
//! underneath (files deleted from /dev/shm) are recreated in place
//! ([`gearwatch_ipc::health`]).
//!
//! [`SimCore`] (`core.rs`) is the machine and its control logic without ports, tested
//! in-process; [`SimDaemon`] here adds the publisher, the control server and pacing.

mod core;
mod settings;

pub use self::core::{Change, MachineState, Prepared, Requested, SimCore};
use super::{DaemonError, Signals, error_chain, machine_name};
use gearwatch_ipc as ipc;
use gearwatch_ipc::control::{ControlReply, ControlRequest, control_service};
use gearwatch_ipc::health::{ServiceWatch, Watched};
use gearwatch_ipc::{control_port, publish::FramePublisher};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::{MessagingPattern, ipc as ioxipc};
pub use settings::{Pace, SimSettings};
use std::time::{Duration, Instant};

type PendingRequest = ActiveRequest<ioxipc::Service, ControlRequest, (), ControlReply, ()>;

/// The simulator's iceoryx2 ports, opened together and dropped together (so that a
/// service removed underneath can be recreated: see [`gearwatch_ipc::health`]).
struct SimPorts {
    publisher: FramePublisher,
    server: Server<ioxipc::Service, ControlRequest, (), ControlReply, ()>,
    // Kept last: the ports above must drop before their node.
    node: iceoryx2::node::Node<ioxipc::Service>,
}

impl SimPorts {
    fn open(machine: &str, channels: usize, samples: usize) -> Result<Self, DaemonError> {
        let node = ipc::node(&format!("gearwatch-sim-{machine}"))?;
        let publisher = FramePublisher::new(&node, machine, channels, samples)?;
        let server = control_port::server(&node, machine)?;
        Ok(Self {
            publisher,
            server,
            node,
        })
    }
}

/// The services the simulator checks are still there.
fn watched_services(machine: &str) -> Vec<Watched> {
    vec![
        Watched::new(
            ipc::accel_service(machine),
            MessagingPattern::PublishSubscribe,
        ),
        Watched::new(ipc::accel_event_service(machine), MessagingPattern::Event),
        Watched::new(control_service(machine), MessagingPattern::RequestResponse),
    ]
}

/// The simulator daemon: [`SimCore`] plus its ports and pacing.
pub struct SimDaemon {
    core: SimCore,
    machine: String,
    /// `None` while the services are being recreated; the machine runs on meanwhile.
    ports: Option<SimPorts>,
    services: ServiceWatch,
    /// Frames computed while no ports were open (not published).
    unpublished: u64,
    /// The requester waiting for the change in preparation.
    pending: Option<PendingRequest>,
}

impl SimDaemon {
    /// Builds the model and opens the frame and control services.
    pub fn new(settings: SimSettings) -> Result<Self, DaemonError> {
        let core = SimCore::new(settings)?;
        let machine = machine_name(core.config(), core.settings.machine.as_deref())?;
        super::use_prefix(core.settings.iox_prefix.as_deref(), core.config())?;
        let nch = core.payload_channels();
        let ports = SimPorts::open(&machine, nch, core.settings.frame_samples)?;
        tracing::info!(
            machine = %machine, channels = nch, samples = core.settings.frame_samples,
            sample_rate_hz = core.sim.sample_rate(), plant = !core.settings.ideal,
            pace = ?core.settings.pace, "publishing on {}", ipc::accel_service(&machine)
        );
        Ok(Self {
            core,
            services: ServiceWatch::new(watched_services(&machine)),
            machine,
            ports: Some(ports),
            unpublished: 0,
            pending: None,
        })
    }

    /// Publishes until a stop is requested; serves control and reloads between frames.
    pub fn run(&mut self, signals: &Signals) -> Result<(), DaemonError> {
        let start = Instant::now();
        let mut published = 0u64;
        while !signals.stopping() {
            self.finish_changes();
            if signals.take_reload() {
                self.reload();
            }
            if self.services.due() {
                self.check_services();
            }
            self.serve_control()?;
            self.publish()?;
            published += 1;
            self.pace(start, published, signals);
        }
        let wall = start.elapsed().as_secs_f64();
        tracing::info!(
            machine = %self.machine,
            frames = self.core.frames(),
            simulated_s = self.core.simulated_s(),
            pace_achieved = self.core.simulated_s() / wall.max(1e-9),
            "stopped"
        );
        Ok(())
    }

    /// Switches in a prepared change and answers its requester.
    fn finish_changes(&mut self) {
        if let Some(reply) = self.core.poll()
            && let Some(p) = self.pending.take()
        {
            let _ = p.send_copy(reply);
        }
    }

    /// SIGHUP.
    fn reload(&mut self) {
        match self.core.reload() {
            Ok(_) => {}
            Err(e) => tracing::error!(
                "SIGHUP: config not reloaded, keeping the old one: {}",
                error_chain(&e)
            ),
        }
    }

    /// Every few seconds: are the services still there? When one was removed
    /// underneath (its files deleted from /dev/shm), drop every port and open them
    /// again; the machine keeps running, and frames computed meanwhile are counted,
    /// not published.
    fn check_services(&mut self) {
        let (nch, samples) = (
            self.core.payload_channels(),
            self.core.settings.frame_samples,
        );
        let Self {
            machine,
            ports,
            services,
            pending,
            ..
        } = self;
        let reopened = services.keep(
            machine,
            ports,
            |p| &p.node,
            // The requester of a change in preparation is on the lost service.
            |_| *pending = None,
            || SimPorts::open(machine, nch, samples),
        );
        if reopened {
            tracing::warn!(
                machine = %self.machine, unpublished_frames = self.unpublished,
                "iceoryx2 services recreated; publishing again"
            );
            self.unpublished = 0;
        }
    }

    /// Answers the control requests that arrived.
    fn serve_control(&mut self) -> Result<(), DaemonError> {
        let Some(ports) = &self.ports else {
            return Ok(());
        };
        loop {
            let req = match ports.server.receive() {
                Ok(Some(req)) => req,
                Ok(None) => return Ok(()),
                Err(e) => {
                    // A broken request must not stop the machine: log it and go on.
                    tracing::error!("control receive failed: {e}");
                    return Ok(());
                }
            };
            let r = *req.payload();
            match self.core.request(&r) {
                Requested::Reply(reply) => {
                    let _ = req.send_copy(*reply);
                }
                Requested::Started => self.pending = Some(req),
            }
        }
    }

    /// Runs one frame and publishes it in place in shared memory.
    fn publish(&mut self) -> Result<(), DaemonError> {
        let (header, block, keys) = self.core.next_frame();
        let Some(ports) = &mut self.ports else {
            self.unpublished += 1;
            return Ok(());
        };
        let (s, nch) = (header.samples as usize, block.channels.len());
        ports.publisher.publish(header, |i| {
            let c = i / s;
            if c < nch {
                block.channels[c][i % s] as f32
            } else {
                keys[c - nch][i % s]
            }
        })?;
        Ok(())
    }

    /// Sleeps until frame `published` is due at the pace factor, in short slices so a
    /// stop request is served within ~10 ms.
    fn pace(&self, start: Instant, published: u64, signals: &Signals) {
        let Pace::Factor(f) = self.core.settings.pace else {
            return;
        };
        let frame_s = self.core.settings.frame_samples as f64 / self.core.sim.sample_rate();
        let due = start + Duration::from_secs_f64(published as f64 * frame_s / f);
        while !signals.stopping() {
            let now = Instant::now();
            if now >= due {
                break;
            }
            std::thread::sleep((due - now).min(Duration::from_millis(10)));
        }
    }
}

/// gearwatch-sim's whole run: the daemon until SIGINT/SIGTERM.
pub fn run(settings: SimSettings, signals: &Signals) -> Result<(), DaemonError> {
    SimDaemon::new(settings)?.run(signals)
}

#[cfg(test)]
mod tests;
