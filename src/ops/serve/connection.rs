//! One client's connection: the handshake, then requests until shut-down, disconnect or a refused
//! request; what was done is kept in the laboratory's recording whatever the end.

use crate::ops::serve::lab::{Lab, initial_stiffness};
use crate::ops::serve::protocol::{
    self, HANDSHAKE_BYTES, Measured, Request, Sizes, encode_matrix, encode_measured,
};
use marths_benchmark::DT_S;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// How a connection ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The client sent 99 (shut down).
    Shutdown,
    /// The client closed the connection between messages (`mid_step`: after a trial that was
    /// not committed).
    Disconnected {
        /// A trial had been taken and not committed.
        mid_step: bool,
    },
    /// The connection was closed by the server: what and where.
    Refused(String),
}

/// What a connection did.
pub struct Outcome {
    /// How it ended.
    pub end: End,
    /// The laboratory, with its recording (`None` when the handshake was refused or the
    /// laboratory could not be set up).
    pub lab: Option<Lab>,
    /// The sizes the client declared.
    pub sizes: Option<Sizes>,
    /// Requests served.
    pub requests: u64,
    /// Time spent serving requests (from a request's arrival to its reply), and the longest.
    pub busy: Duration,
    /// The longest time a trial took to serve.
    pub slowest_trial: Duration,
    /// Wall time from the first request to the end.
    pub wall: Duration,
}

/// Reads exactly `buf.len()` bytes; `Ok(n < len)` when the peer closed after `n` bytes.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Serves one client on `stream` with a laboratory from `new_lab`, until it shuts down,
/// disconnects or sends a request that is refused.
pub fn run(
    stream: &mut (impl Read + Write),
    new_lab: impl FnOnce() -> anyhow::Result<Lab>,
) -> Outcome {
    let mut out = Outcome {
        end: End::Disconnected { mid_step: false },
        lab: None,
        sizes: None,
        requests: 0,
        busy: Duration::ZERO,
        slowest_trial: Duration::ZERO,
        wall: Duration::ZERO,
    };
    let mut hs = [0u8; HANDSHAKE_BYTES];
    match read_full(stream, &mut hs) {
        Ok(HANDSHAKE_BYTES) => {}
        Ok(n) => {
            out.end = End::Refused(format!(
                "the handshake ended after {n} of {HANDSHAKE_BYTES} bytes"
            ));
            return out;
        }
        Err(e) => {
            out.end = End::Refused(format!("reading the handshake: {e}"));
            return out;
        }
    }
    let sizes = match Sizes::parse(&hs) {
        Ok(s) => s,
        Err(e) => {
            out.end = End::Refused(format!("handshake refused: {e}"));
            return out;
        }
    };
    out.sizes = Some(sizes);
    match new_lab() {
        Ok(lab) => out.lab = Some(lab),
        Err(e) => {
            out.end = End::Refused(format!("the laboratory could not be set up: {e:#}"));
            return out;
        }
    }
    let lab = out.lab.as_mut().expect("set above");
    let mut buf = vec![0u8; sizes.message_bytes()];
    let mut first_time: Option<f64> = None;
    let mut uncommitted = false;
    let start = Instant::now();
    let stiffness = initial_stiffness();
    let zero = [[0.0; 2]; 2];
    loop {
        let n = match read_full(stream, &mut buf) {
            Ok(n) => n,
            Err(e) => {
                out.end = End::Refused(format!(
                    "reading message {} failed at t = {} s: {e}",
                    out.requests + 1,
                    lab.time()
                ));
                break;
            }
        };
        if n == 0 {
            out.end = End::Disconnected {
                mid_step: uncommitted,
            };
            break;
        }
        if n < buf.len() {
            out.end = End::Refused(format!(
                "message {} ended after {n} of {} bytes (dataSize {} doubles) at t = {} s",
                out.requests + 1,
                buf.len(),
                sizes.data_size,
                lab.time()
            ));
            break;
        }
        let arrived = Instant::now();
        out.requests += 1;
        let where_ = |lab: &Lab, k: u64| format!("message {k} at t = {} s", lab.time());
        let request = match protocol::parse_request(&sizes, &buf) {
            Ok(r) => r,
            Err(e) => {
                out.end = End::Refused(format!("{}: {e}", where_(lab, out.requests)));
                break;
            }
        };
        let reply = match request {
            Request::SetTrial(t) => {
                let time = t.time.expect("the handshake requires the trial time");
                let t0 = *first_time.get_or_insert(time);
                let samples = (time - t0) / DT_S;
                let k = samples.round();
                if (samples - k).abs() > 1e-6 * samples.abs().max(1.0) || k < 0.0 {
                    out.end = End::Refused(format!(
                        "{}: trial time {time} s is {samples} samples after the first trial's \
                         {t0} s; the laboratory steps whole samples of 1/1024 s (use dt = k/1024 s)",
                        where_(lab, out.requests)
                    ));
                    break;
                }
                if let Err(e) = lab.trial(k as u64, t.disp) {
                    out.end = End::Refused(format!("{}: {e:#}", where_(lab, out.requests)));
                    break;
                }
                uncommitted = true;
                let took = arrived.elapsed();
                out.slowest_trial = out.slowest_trial.max(took);
                None
            }
            Request::Commit => {
                uncommitted = false;
                None
            }
            Request::GetDaq | Request::GetForce => {
                let (disp, force) = lab.measured();
                Some(encode_measured(
                    &sizes,
                    &Measured {
                        disp,
                        force,
                        time: lab.time(),
                    },
                ))
            }
            Request::GetStiffness => Some(encode_matrix(&sizes, &stiffness)),
            Request::GetDamping | Request::GetMass => Some(encode_matrix(&sizes, &zero)),
            Request::Shutdown => {
                out.end = End::Shutdown;
                break;
            }
        };
        if let Some(r) = reply
            && let Err(e) = stream.write_all(&r).and_then(|_| stream.flush())
        {
            out.end = End::Refused(format!(
                "{}: sending the reply failed: {e}",
                where_(lab, out.requests)
            ));
            break;
        }
        out.busy += arrived.elapsed();
    }
    out.wall = start.elapsed();
    out
}
