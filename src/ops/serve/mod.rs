//! `marths serve`: the virtual laboratory as an element server for OpenSees's `genericClient`
//! element (docs/opensees.md): the protocol codec ([`protocol`]), the laboratory behind the
//! element ([`lab`]), one client's connection ([`connection`]) and the server that takes one client at
//! a time and writes the recording of each ([`serve`]).

pub mod connection;
pub mod lab;
pub mod protocol;

use crate::engine::run::write_atomic;
use anyhow::{Context, Result};
use connection::{End, Outcome};
use lab::{LabFmus, tracking_criteria};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

/// How the server runs.
pub struct ServeOptions {
    /// Where each client's `results.csv`, `results.units.json` and `metrics.json` go.
    pub out: PathBuf,
    /// Exit after the first client.
    pub once: bool,
    /// What the laboratory is (controller, plant, noise, sub-steps), written into metrics.json.
    pub settings: serde_json::Value,
}

fn log(msg: &str) {
    eprintln!("marths serve: {msg}");
}

/// Serves clients on `listener` one at a time, each with a fresh laboratory from `fmus`; a
/// client that connects while another is served is told so in the log and disconnected.
pub fn serve(listener: TcpListener, fmus: &LabFmus, opts: &ServeOptions) -> Result<()> {
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let busy = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel::<(TcpStream, String)>();
    let acceptor_busy = Arc::clone(&busy);
    std::thread::spawn(move || {
        for conn in listener.incoming() {
            let stream = match conn {
                Ok(s) => s,
                Err(e) => {
                    log(&format!("accepting a connection failed: {e}"));
                    continue;
                }
            };
            let peer = stream
                .peer_addr()
                .map(|a| a.to_string())
                .unwrap_or_else(|_| "an unknown address".into());
            if acceptor_busy
                .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
                .is_err()
            {
                log(&format!(
                    "client {peer} refused: another client is being served (one at a time)"
                ));
                let _ = stream.shutdown(Shutdown::Both);
                continue;
            }
            if tx.send((stream, peer)).is_err() {
                break;
            }
        }
    });
    for (stream, peer) in rx {
        log(&format!("client {peer} connected"));
        let _ = stream.set_nodelay(true);
        let mut stream = QuickAck(stream);
        let outcome = connection::run(&mut stream, || fmus.instantiate());
        // Free before the connection closes: a client that sees it closed may connect at once
        // (it waits in the channel until this recording is written).
        busy.store(false, Ordering::SeqCst);
        let _ = stream.0.shutdown(Shutdown::Both);
        drop(stream);
        report(&peer, outcome, opts);
        if opts.once {
            break;
        }
    }
    Ok(())
}

/// A client's connection that acknowledges every message at once. The element writes a request
/// that has no reply (a trial) and then one that has; with Nagle's algorithm on its side and
/// delayed acknowledgements on ours, the second would wait for the first's acknowledgement, about
/// 40 ms on Linux, at every step. Linux resets `TCP_QUICKACK` after some reads, so it is set again
/// before each.
struct QuickAck(TcpStream);

impl std::io::Read for QuickAck {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            let one: libc::c_int = 1;
            // SAFETY: a valid socket descriptor and a c_int option value of the size given.
            unsafe {
                libc::setsockopt(
                    self.0.as_raw_fd(),
                    libc::IPPROTO_TCP,
                    libc::TCP_QUICKACK,
                    (&one as *const libc::c_int).cast(),
                    std::mem::size_of::<libc::c_int>() as libc::socklen_t,
                );
            }
        }
        self.0.read(buf)
    }
}

impl std::io::Write for QuickAck {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// Logs how a connection ended and writes its recording (when it recorded any sample).
fn report(peer: &str, mut o: Outcome, opts: &ServeOptions) {
    let how = match &o.end {
        End::Shutdown => "shut down by the client".to_string(),
        End::Disconnected { mid_step: false } => "the client disconnected".to_string(),
        End::Disconnected { mid_step: true } => {
            "the client disconnected in mid-step (after a trial it did not commit)".to_string()
        }
        End::Refused(why) => format!("closed by the server: {why}"),
    };
    log(&format!("client {peer}: {how}"));
    let Some(lab) = o.lab.as_mut() else {
        return;
    };
    if let Err(e) = lab.terminate() {
        log(&format!("terminating the laboratory: {e:#}"));
    }
    match write_results(&opts.out, &o, &how, &opts.settings) {
        Ok(samples) => log(&format!(
            "client {peer}: {samples} samples ({} s) recorded in {}",
            (samples.max(1) - 1) as f64 * marths_benchmark::DT_S,
            opts.out.display()
        )),
        Err(e) => log(&format!(
            "client {peer}: writing the recording failed: {e:#}"
        )),
    }
}

fn write_results(
    dir: &Path,
    o: &Outcome,
    how: &str,
    settings: &serde_json::Value,
) -> Result<usize> {
    let lab = o.lab.as_ref().expect("checked by the caller");
    let rec = lab.recording();
    rec.write_csv(&dir.join("results.csv"))?;
    write_atomic(
        &dir.join("results.units.json"),
        &serde_json::to_string_pretty(&rec.units_json())?,
    )?;
    let samples = rec.time.len();
    let steps = samples.saturating_sub(1).max(1) as f64;
    let mut m = serde_json::json!({
        "end": how,
        "completed": matches!(o.end, End::Shutdown),
        "samples": samples,
        "duration_s": (samples.max(1) - 1) as f64 * marths_benchmark::DT_S,
        "requests": o.requests,
        "wall_s": o.wall.as_secs_f64(),
        "server_time_per_sample_ms": 1000.0 * o.busy.as_secs_f64() / steps,
        "slowest_trial_ms": 1000.0 * o.slowest_trial.as_secs_f64(),
        "laboratory": settings,
    });
    if let Some(s) = &o.sizes {
        m["sizes"] = serde_json::json!({"ctrl": s.ctrl, "daq": s.daq, "data_size": s.data_size});
    }
    for (k, v) in tracking_criteria(&rec).unwrap_or_default() {
        m[k] = serde_json::json!(v);
    }
    write_atomic(
        &dir.join("metrics.json"),
        &serde_json::to_string_pretty(&m)?,
    )?;
    Ok(samples)
}
