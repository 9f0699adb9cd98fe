//! The element-server protocol of OpenSees's `genericClient` element over a TCP socket, written
//! from its description (docs/opensees.md "Protocol"): raw native-endian arrays, no header.
//!
//! * The client's first message is 11 `int32`: the sizes of the control (trial) vectors
//!   displacement, velocity, acceleration, force, time; of the data-acquisition (measured)
//!   vectors displacement, velocity, acceleration, force, time; and `dataSize`.
//! * Every later message, in both directions, is `dataSize` `f64`. A request's element 0 is the
//!   action; a trial response follows it as displacement, velocity, acceleration, force, time in
//!   that order, each of its declared size. A reply holds the measured vectors in the same order
//!   from element 0, or an n x n matrix (row-major) from element 0.

use std::fmt;

/// The size of the handshake, bytes (11 `int32`).
pub const HANDSHAKE_BYTES: usize = 11 * 4;

/// The largest `dataSize` accepted (doubles per message): a declared size is what the server
/// allocates and reads, so it is bounded (the client's own default is 256).
pub const MAX_DATA_SIZE: usize = 1 << 16;

/// The interface DOFs the laboratory stands behind: horizontal displacement and rotation.
pub const INTERFACE_DOFS: usize = 2;

/// The sizes the client declares in its handshake.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizes {
    /// Control (trial) displacement, velocity, acceleration, force, time.
    pub ctrl: [usize; 5],
    /// Measured (data-acquisition) displacement, velocity, acceleration, force, time.
    pub daq: [usize; 5],
    /// Doubles per message.
    pub data_size: usize,
}

/// Why a handshake is refused.
#[derive(Debug, Clone, PartialEq)]
pub struct HandshakeError(pub String);

impl fmt::Display for HandshakeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

const NAMES: [&str; 5] = ["displacement", "velocity", "acceleration", "force", "time"];

impl Sizes {
    /// Decodes and checks the handshake: `bytes` are the 11 native-endian `int32`.
    pub fn parse(bytes: &[u8; HANDSHAKE_BYTES]) -> Result<Self, HandshakeError> {
        let v: Vec<i32> = bytes
            .chunks_exact(4)
            .map(|c| i32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if let Some(i) = v.iter().position(|&s| s < 0) {
            return Err(HandshakeError(format!(
                "size {} of 11 is negative ({}): not a genericClient handshake {v:?}",
                i + 1,
                v[i]
            )));
        }
        let u: Vec<usize> = v.iter().map(|&s| s as usize).collect();
        let s = Sizes {
            ctrl: [u[0], u[1], u[2], u[3], u[4]],
            daq: [u[5], u[6], u[7], u[8], u[9]],
            data_size: u[10],
        };
        let n = INTERFACE_DOFS;
        if s.ctrl[0] != n {
            return Err(HandshakeError(format!(
                "the element has {} trial displacements; the laboratory takes {n} (horizontal \
                 displacement and rotation of the interface joint, in that order); sizes {v:?}",
                s.ctrl[0]
            )));
        }
        for (what, sizes) in [("trial", &s.ctrl), ("measured", &s.daq)] {
            for (k, &size) in sizes.iter().enumerate().take(4) {
                if size != 0 && size != n {
                    return Err(HandshakeError(format!(
                        "{what} {} has size {size}; 0 or {n} expected; sizes {v:?}",
                        NAMES[k]
                    )));
                }
            }
            if sizes[4] > 1 {
                return Err(HandshakeError(format!(
                    "{what} time has size {}; 0 or 1 expected; sizes {v:?}",
                    sizes[4]
                )));
            }
        }
        if s.ctrl[4] != 1 {
            return Err(HandshakeError(format!(
                "the element sends no trial time; the laboratory needs it to know how many samples \
                 a step is; sizes {v:?}"
            )));
        }
        if s.daq[3] != n {
            return Err(HandshakeError(format!(
                "the element asks for {} measured forces; the laboratory measures {n}; sizes {v:?}",
                s.daq[3]
            )));
        }
        let need = (1 + s.ctrl.iter().sum::<usize>())
            .max(s.daq.iter().sum())
            .max(n * n);
        if s.data_size < need || s.data_size > MAX_DATA_SIZE {
            return Err(HandshakeError(format!(
                "dataSize {} is outside {need} ..= {MAX_DATA_SIZE} doubles; sizes {v:?}",
                s.data_size
            )));
        }
        Ok(s)
    }

    /// The handshake bytes of these sizes (native-endian `int32`).
    pub fn to_bytes(&self) -> [u8; HANDSHAKE_BYTES] {
        let mut b = [0u8; HANDSHAKE_BYTES];
        let all = self.ctrl.iter().chain(&self.daq).chain([&self.data_size]);
        for (i, &s) in all.enumerate() {
            b[4 * i..4 * i + 4].copy_from_slice(&(s as i32).to_ne_bytes());
        }
        b
    }

    /// Bytes per message.
    pub fn message_bytes(&self) -> usize {
        self.data_size * 8
    }

    /// Offset (in doubles, within a request) of trial vector `k` (0 displacement ... 4 time).
    fn ctrl_offset(&self, k: usize) -> usize {
        1 + self.ctrl[..k].iter().sum::<usize>()
    }

    /// Offset (in doubles, within a reply) of measured vector `k` (0 displacement ... 4 time).
    fn daq_offset(&self, k: usize) -> usize {
        self.daq[..k].iter().sum()
    }
}

/// What a request asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// 3: set the trial response (no reply).
    SetTrial(Trial),
    /// 5: commit the state (no reply).
    Commit,
    /// 6: the measured response (every declared measured vector).
    GetDaq,
    /// 10: the measured restoring force.
    GetForce,
    /// 12 or 13: the initial or the tangent stiffness.
    GetStiffness,
    /// 14: the damping matrix.
    GetDamping,
    /// 15: the mass matrix.
    GetMass,
    /// 99: shut down.
    Shutdown,
}

/// A trial response: what the element imposes (units of the model: m and rad, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    /// Horizontal displacement (m) and rotation (rad, counter-clockwise) of the interface joint.
    pub disp: [f64; INTERFACE_DOFS],
    /// The analysis time of the trial, if the element sends it (s).
    pub time: Option<f64>,
}

/// Why a request is refused.
#[derive(Debug, Clone, PartialEq)]
pub struct RequestError(pub String);

impl fmt::Display for RequestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Decodes one request of `sizes.data_size` doubles (native-endian bytes).
pub fn parse_request(sizes: &Sizes, bytes: &[u8]) -> Result<Request, RequestError> {
    if bytes.len() != sizes.message_bytes() {
        return Err(RequestError(format!(
            "a message of {} bytes; {} expected",
            bytes.len(),
            sizes.message_bytes()
        )));
    }
    let at = |i: usize| f64::from_ne_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8 bytes"));
    let action = at(0);
    Ok(match action {
        3.0 => {
            let o = sizes.ctrl_offset(0);
            let disp = [at(o), at(o + 1)];
            if let Some(i) = disp.iter().position(|d| !d.is_finite()) {
                return Err(RequestError(format!(
                    "trial displacement {} ({}) is {}",
                    i + 1,
                    ["horizontal", "rotation"][i],
                    disp[i]
                )));
            }
            let time = (sizes.ctrl[4] == 1).then(|| at(sizes.ctrl_offset(4)));
            if let Some(t) = time.filter(|t| !t.is_finite()) {
                return Err(RequestError(format!("trial time is {t}")));
            }
            Request::SetTrial(Trial { disp, time })
        }
        5.0 => Request::Commit,
        6.0 => Request::GetDaq,
        10.0 => Request::GetForce,
        12.0 | 13.0 => Request::GetStiffness,
        14.0 => Request::GetDamping,
        15.0 => Request::GetMass,
        99.0 => Request::Shutdown,
        a => {
            return Err(RequestError(format!(
                "unknown action {a} (known: 3, 5, 6, 10, 12, 13, 14, 15, 99)"
            )));
        }
    })
}

/// What the laboratory measured at the last trial (the model's units: m, rad, N, N*m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measured {
    /// Interface displacement and rotation rebuilt from the measured actuators.
    pub disp: [f64; INTERFACE_DOFS],
    /// The restoring force and moment on the element's DOFs.
    pub force: [f64; INTERFACE_DOFS],
    /// The laboratory's time (s).
    pub time: f64,
}

/// A reply of `sizes.data_size` doubles with the declared measured vectors (the velocity and
/// acceleration, when declared, are zero: the laboratory measures displacements).
pub fn encode_measured(sizes: &Sizes, m: &Measured) -> Vec<u8> {
    let mut v = vec![0.0; sizes.data_size];
    if sizes.daq[0] == INTERFACE_DOFS {
        let o = sizes.daq_offset(0);
        v[o..o + INTERFACE_DOFS].copy_from_slice(&m.disp);
    }
    let o = sizes.daq_offset(3);
    v[o..o + INTERFACE_DOFS].copy_from_slice(&m.force);
    if sizes.daq[4] == 1 {
        v[sizes.daq_offset(4)] = m.time;
    }
    to_bytes(&v)
}

/// A reply of `sizes.data_size` doubles holding the n x n matrix `m` (row-major) from element 0.
pub fn encode_matrix(sizes: &Sizes, m: &[[f64; INTERFACE_DOFS]; INTERFACE_DOFS]) -> Vec<u8> {
    let mut v = vec![0.0; sizes.data_size];
    for (i, row) in m.iter().enumerate() {
        v[i * INTERFACE_DOFS..(i + 1) * INTERFACE_DOFS].copy_from_slice(row);
    }
    to_bytes(&v)
}

/// A request of `sizes.data_size` doubles: `action`, then `trial` at the displacement and time
/// offsets (what a client sends; for tests and probes).
pub fn encode_request(sizes: &Sizes, action: f64, trial: Option<&Trial>) -> Vec<u8> {
    let mut v = vec![0.0; sizes.data_size];
    v[0] = action;
    if let Some(t) = trial {
        let o = sizes.ctrl_offset(0);
        v[o..o + INTERFACE_DOFS].copy_from_slice(&t.disp);
        if let (Some(time), 1) = (t.time, sizes.ctrl[4]) {
            v[sizes.ctrl_offset(4)] = time;
        }
    }
    to_bytes(&v)
}

fn to_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_ne_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sizes openseespy's genericClient sends for one node with two DOFs.
    fn client_sizes() -> Sizes {
        Sizes {
            ctrl: [2, 2, 2, 0, 1],
            daq: [0, 0, 0, 2, 0],
            data_size: 256,
        }
    }

    #[test]
    fn handshake_round_trips_and_bad_sizes_are_refused_with_the_reason() {
        let s = client_sizes();
        assert_eq!(Sizes::parse(&s.to_bytes()), Ok(s));
        let bad = |f: &dyn Fn(&mut Sizes)| {
            let mut t = client_sizes();
            f(&mut t);
            Sizes::parse(&t.to_bytes()).unwrap_err().0
        };
        assert!(bad(&|t| t.ctrl[0] = 3).contains("3 trial displacements"));
        assert!(bad(&|t| t.daq[3] = 0).contains("0 measured forces"));
        assert!(bad(&|t| t.ctrl[4] = 0).contains("no trial time"));
        assert!(bad(&|t| t.data_size = 3).contains("dataSize 3"));
        assert!(bad(&|t| t.data_size = MAX_DATA_SIZE + 1).contains("outside"));
        let mut b = s.to_bytes();
        b[40..44].copy_from_slice(&(-1i32).to_ne_bytes());
        assert!(Sizes::parse(&b).unwrap_err().0.contains("negative"));
    }

    #[test]
    fn a_trial_is_read_at_the_declared_offsets() {
        let s = client_sizes();
        let t = Trial {
            disp: [0.001, -0.002],
            time: Some(0.5),
        };
        let b = encode_request(&s, 3.0, Some(&t));
        // [action, d1, d2, v1, v2, a1, a2, t]: the time is element 7.
        assert_eq!(f64::from_ne_bytes(b[56..64].try_into().unwrap()), 0.5);
        assert_eq!(parse_request(&s, &b), Ok(Request::SetTrial(t)));
        let nan = encode_request(
            &s,
            3.0,
            Some(&Trial {
                disp: [f64::NAN, 0.0],
                time: Some(0.5),
            }),
        );
        assert!(parse_request(&s, &nan).unwrap_err().0.contains("NaN"));
        let unknown = encode_request(&s, 7.0, None);
        assert!(
            parse_request(&s, &unknown)
                .unwrap_err()
                .0
                .contains("action 7")
        );
        assert!(parse_request(&s, &b[..100]).is_err());
    }

    #[test]
    fn replies_hold_the_force_and_the_matrix_from_element_zero() {
        let s = client_sizes();
        let m = Measured {
            disp: [1.0, 2.0],
            force: [3.0, 4.0],
            time: 5.0,
        };
        let r = encode_measured(&s, &m);
        assert_eq!(r.len(), 256 * 8);
        let at = |b: &[u8], i: usize| f64::from_ne_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
        assert_eq!([at(&r, 0), at(&r, 1), at(&r, 2)], [3.0, 4.0, 0.0]);
        let k = encode_matrix(&s, &[[1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(
            [at(&k, 0), at(&k, 1), at(&k, 2), at(&k, 3)],
            [1.0, 2.0, 3.0, 4.0]
        );
    }
}
