//! Latency benchmarking of the detector (`gearctl bench`): [`replay`] (the frames: one
//! hunting period of the simulator's output, replayed), [`publisher`] (the publisher
//! process's loop, shared memory or Unix socket, fixed interval), [`stats`] (stamps into
//! hdrhistogram percentiles and the JSON shape), [`steady`] (a monitor past learning,
//! fed in process: the compute bench and the allocation test), [`raw`] (the anchors: plain iceoryx2
//! and a plain socket, same bytes, no gearwatch code), [`roofline`] (this core's load and
//! multiply-add rates, the integrator bench's floor). The detector side is the production
//! daemon with `--stamps` (`ipc::stamps`); the orchestration is in `tools/gearctl`.

pub mod fleet_steady;
pub mod publisher;
pub mod raw;
pub mod replay;
pub mod roofline;
pub mod stats;
pub mod steady;
