//! Zero-pole-gain data and their realisation as cascades of first- and second-order sections.
//!
//! Companion (controllable canonical) forms of high-order transfer functions are numerically
//! poor (their Riccati solutions lose many digits). Here every SISO transfer function is realised
//! as a cascade of sections of order 1 or 2, each with a scaled (balanced-like) 2x2 block, and
//! transfer matrices are assembled entry by entry and reduced to a minimal, balanced realisation.

use crate::linalg::eigenvalues;
use crate::ss::{StateSpace, block_diag};
use crate::{C64, ControlError, Mat, Result};

/// `H(s) = gain * prod(s - z_i) / prod(s - p_i)`, real-rational (complex roots in conjugate pairs).
#[derive(Debug, Clone, PartialEq)]
pub struct Zpk {
    /// Zeros z_i (rad/s for a continuous system), complex ones in conjugate pairs.
    pub zeros: Vec<C64>,
    /// Poles p_i (rad/s), complex ones in conjugate pairs.
    pub poles: Vec<C64>,
    /// Leading coefficient of the numerator (not the static gain: for the benchmark's H11,
    /// 2165.2 against H11(0) = 0.86381; docs/benchmark.md "Control plant").
    pub gain: f64,
}

/// Roots closer to the real axis than this (relative) are treated as real.
const REAL_TOL: f64 = 1e-10;

impl Zpk {
    /// From zeros, poles and the numerator's leading coefficient, taken as given (no check that
    /// complex roots come in conjugate pairs; [`Zpk::to_ss`] checks that).
    pub fn new(zeros: Vec<C64>, poles: Vec<C64>, gain: f64) -> Self {
        Self { zeros, poles, gain }
    }

    /// Real zeros and poles.
    pub fn real(zeros: &[f64], poles: &[f64], gain: f64) -> Self {
        Self::new(
            zeros.iter().map(|&z| C64::new(z, 0.0)).collect(),
            poles.iter().map(|&p| C64::new(p, 0.0)).collect(),
            gain,
        )
    }

    /// From polynomial coefficients, highest power first: `num(s)/den(s)`.
    pub fn from_tf(num: &[f64], den: &[f64]) -> Result<Self> {
        let num = strip_leading_zeros(num);
        let den = strip_leading_zeros(den);
        if den.is_empty() || num.is_empty() {
            return Err(ControlError::InvalidParameter(
                "transfer function with a zero polynomial".into(),
            ));
        }
        Ok(Self {
            zeros: roots(num),
            poles: roots(den),
            gain: num[0] / den[0],
        })
    }

    /// Value at the complex point `s`.
    pub fn eval(&self, s: C64) -> C64 {
        let n: C64 = self.zeros.iter().map(|z| s - z).product();
        let d: C64 = self.poles.iter().map(|p| s - p).product();
        n / d * self.gain
    }

    /// Realisation as a cascade of first- and second-order sections.
    pub fn to_ss(&self) -> Result<StateSpace> {
        if !self.gain.is_finite()
            || self
                .zeros
                .iter()
                .chain(&self.poles)
                .any(|r| !(r.re.is_finite() && r.im.is_finite()))
        {
            return Err(ControlError::InvalidParameter(
                "zero-pole-gain data must be finite".into(),
            ));
        }
        if self.zeros.len() > self.poles.len() {
            return Err(ControlError::InvalidParameter(format!(
                "improper transfer function ({} zeros, {} poles)",
                self.zeros.len(),
                self.poles.len()
            )));
        }
        if self.gain == 0.0 {
            return Ok(StateSpace::gain(Mat::zeros(1, 1)));
        }
        let (pole_pairs, pole_reals) = split_roots(&self.poles)?;
        let (mut zero_pairs, mut zero_reals) = split_roots(&self.zeros)?;
        // Each section: denominator roots, numerator (as real polynomial factors).
        struct Section {
            den: Vec<f64>, // monic coefficients, highest first: [1, a1] or [1, a1, a0]
            num: Vec<f64>, // monic product of the assigned zero factors
        }
        let mut sections: Vec<Section> = Vec::new();
        for p in &pole_pairs {
            let den = vec![1.0, -2.0 * p.re, p.norm_sqr()];
            let num = match zero_pairs.pop() {
                Some(z) => vec![1.0, -2.0 * z.re, z.norm_sqr()],
                None => vec![1.0],
            };
            sections.push(Section { den, num });
        }
        let mut reals = pole_reals.clone();
        // Complex zero pairs left over need a second-order section made of two real poles.
        while let Some(z) = zero_pairs.pop() {
            let (Some(p1), Some(p2)) = (reals.pop(), reals.pop()) else {
                return Err(ControlError::InvalidParameter(
                    "complex zeros cannot be paired with poles".into(),
                ));
            };
            sections.push(Section {
                den: vec![1.0, -(p1 + p2), p1 * p2],
                num: vec![1.0, -2.0 * z.re, z.norm_sqr()],
            });
        }
        for p in reals {
            sections.push(Section {
                den: vec![1.0, -p],
                num: vec![1.0],
            });
        }
        // Remaining real zeros go to sections with spare relative degree.
        for sec in sections.iter_mut() {
            while sec.num.len() < sec.den.len() {
                match zero_reals.pop() {
                    Some(z) => sec.num = poly_mul(&sec.num, &[1.0, -z]),
                    None => break,
                }
            }
        }
        debug_assert!(zero_reals.is_empty());
        // Normalise each section to unit gain at a frequency of the order of its poles, and spread
        // the overall gain evenly over the sections (keeps all matrix entries of similar size).
        let mut total = self.gain;
        let mut blocks = Vec::with_capacity(sections.len());
        for sec in &sections {
            let w_ref = sec
                .den
                .last()
                .map(|c| c.abs().powf(1.0 / (sec.den.len() - 1) as f64))
                .unwrap_or(1.0)
                .max(1e-3);
            let s = C64::new(0.0, w_ref);
            let mag = (poly_eval(&sec.num, s) / poly_eval(&sec.den, s)).norm();
            let norm = if mag.is_finite() && mag > 0.0 {
                1.0 / mag
            } else {
                1.0
            };
            total /= norm;
            let num: Vec<f64> = sec.num.iter().map(|c| c * norm).collect();
            blocks.push(section_ss(&num, &sec.den));
        }
        let n_sec = blocks.len().max(1) as f64;
        let share = total.abs().powf(1.0 / n_sec);
        let mut sys: Option<StateSpace> = None;
        for (i, mut blk) in blocks.into_iter().enumerate() {
            let k = if i == 0 {
                share * total.signum()
            } else {
                share
            };
            blk = blk.scale_output(k);
            sys = Some(match sys {
                None => blk,
                Some(s) => s.series(&blk)?,
            });
        }
        Ok(sys.unwrap_or_else(|| StateSpace::gain(Mat::from_element(1, 1, self.gain))))
    }
}

/// Relative Hankel-singular-value threshold below which a state is removed as non-minimal. The
/// square-root method computes an exactly uncontrollable or unobservable mode's Hankel singular
/// value as about sqrt(machine epsilon) times the largest one (it is the square root of a
/// round-off-sized Gramian eigenvalue), so the threshold must lie well above 1.5e-8.
pub const MINIMAL_HSV_TOL: f64 = 1e-7;

/// Realises a transfer matrix given entry by entry (`entries[i][j]` from input j to output i) and
/// returns a minimal balanced realisation when the result is stable (non-minimal otherwise).
pub fn tf_matrix_to_ss(entries: &[Vec<Zpk>]) -> Result<StateSpace> {
    let p = entries.len();
    let m = entries.first().map(|r| r.len()).unwrap_or(0);
    if p == 0 || m == 0 || entries.iter().any(|r| r.len() != m) {
        return Err(ControlError::Dimension(
            "transfer matrix rows must have equal length".into(),
        ));
    }
    let mut columns: Vec<StateSpace> = Vec::with_capacity(m);
    for j in 0..m {
        let mut col: Option<StateSpace> = None;
        for row in entries.iter() {
            let e = row[j].to_ss()?;
            col = Some(match col {
                None => e,
                Some(c) => StateSpace {
                    a: block_diag(&c.a, &e.a),
                    b: stack_rows(&c.b, &e.b),
                    c: block_diag(&c.c, &e.c),
                    d: stack_rows(&c.d, &e.d),
                    dt: None,
                },
            });
        }
        columns.push(col.expect("at least one row"));
    }
    let mut sys = columns.remove(0);
    for c in columns {
        sys = StateSpace {
            a: block_diag(&sys.a, &c.a),
            b: block_diag(&sys.b, &c.b),
            c: stack_cols(&sys.c, &c.c),
            d: stack_cols(&sys.d, &c.d),
            dt: None,
        };
    }
    for (m, name) in [(&sys.a, "A"), (&sys.b, "B"), (&sys.c, "C"), (&sys.d, "D")] {
        crate::linalg::check_finite(m, &format!("realisation {name}"))?;
    }
    if sys.nstates() > 0 && sys.is_stable() {
        Ok(sys.balreal(MINIMAL_HSV_TOL)?.0)
    } else {
        Ok(sys)
    }
}

fn stack_rows(a: &Mat, b: &Mat) -> Mat {
    let mut m = Mat::zeros(a.nrows() + b.nrows(), a.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut((a.nrows(), 0), b.shape()).copy_from(b);
    m
}

fn stack_cols(a: &Mat, b: &Mat) -> Mat {
    let mut m = Mat::zeros(a.nrows(), a.ncols() + b.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut((0, a.ncols()), b.shape()).copy_from(b);
    m
}

/// State space of `num(s)/den(s)`, `den` monic of degree 1 or 2, `deg num <= deg den`.
/// Second order: `A = [[0, w0], [-a0/w0, -a1]]`, `B = [0, 1]'` with `w0 = sqrt|a0|`, a diagonally
/// scaled companion form whose entries are all of the size of the natural frequency.
fn section_ss(num: &[f64], den: &[f64]) -> StateSpace {
    let order = den.len() - 1;
    let mut n = vec![0.0; den.len() - num.len()];
    n.extend_from_slice(num);
    let d0 = n[0]; // feedthrough (den monic)
    let r: Vec<f64> = n.iter().zip(den).map(|(ni, di)| ni - d0 * di).collect(); // r[0] = 0
    if order == 1 {
        StateSpace {
            a: Mat::from_element(1, 1, -den[1]),
            b: Mat::from_element(1, 1, 1.0),
            c: Mat::from_element(1, 1, r[1]),
            d: Mat::from_element(1, 1, d0),
            dt: None,
        }
    } else {
        let (a1, a0) = (den[1], den[2]);
        let w0 = if a0.abs() > 0.0 { a0.abs().sqrt() } else { 1.0 };
        // (sI - A)^-1 B = [w0, s]' / den  =>  C = [r0 / w0, r1]
        StateSpace {
            a: Mat::from_row_slice(2, 2, &[0.0, w0, -a0 / w0, -a1]),
            b: Mat::from_row_slice(2, 1, &[0.0, 1.0]),
            c: Mat::from_row_slice(1, 2, &[r[2] / w0, r[1]]),
            d: Mat::from_element(1, 1, d0),
            dt: None,
        }
    }
}

/// Splits roots into complex pairs (one representative with Im > 0) and real roots; checks that
/// every complex root has its conjugate.
fn split_roots(roots: &[C64]) -> Result<(Vec<C64>, Vec<f64>)> {
    let mut pairs = Vec::new();
    let mut reals = Vec::new();
    let mut negative: Vec<C64> = Vec::new();
    for r in roots {
        if r.im.abs() <= REAL_TOL * r.norm().max(1.0) {
            reals.push(r.re);
        } else if r.im > 0.0 {
            pairs.push(*r);
        } else {
            negative.push(*r);
        }
    }
    for p in &pairs {
        let pos = negative
            .iter()
            .position(|q| (q.conj() - p).norm() <= 1e-8 * p.norm());
        match pos {
            Some(i) => {
                negative.swap_remove(i);
            }
            None => {
                return Err(ControlError::InvalidParameter(format!(
                    "complex root {p} has no conjugate"
                )));
            }
        }
    }
    if !negative.is_empty() {
        return Err(ControlError::InvalidParameter(
            "complex roots without conjugates".into(),
        ));
    }
    Ok((pairs, reals))
}

fn strip_leading_zeros(p: &[f64]) -> &[f64] {
    let first = p.iter().position(|c| *c != 0.0).unwrap_or(p.len());
    &p[first..]
}

/// Roots of a real polynomial (highest power first) as eigenvalues of its companion matrix.
/// (Used only to find roots: the realisations never use companion form.)
pub fn roots(p: &[f64]) -> Vec<C64> {
    let p = strip_leading_zeros(p);
    let n = p.len().saturating_sub(1);
    if n == 0 {
        return Vec::new();
    }
    let mut comp = Mat::zeros(n, n);
    for j in 0..n {
        comp[(0, j)] = -p[j + 1] / p[0];
    }
    for i in 1..n {
        comp[(i, i - 1)] = 1.0;
    }
    eigenvalues(&comp)
}

/// Product of two polynomials (highest power first).
pub fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; a.len() + b.len() - 1];
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            r[i + j] += ai * bj;
        }
    }
    r
}

/// Horner evaluation at a complex point (highest power first).
pub fn poly_eval(p: &[f64], s: C64) -> C64 {
    p.iter().fold(C64::new(0.0, 0.0), |acc, c| acc * s + c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_fr(h: &Zpk, tol: f64) {
        let sys = h.to_ss().unwrap();
        for w in [0.0, 0.1, 3.0, 50.0, 700.0, 1e4] {
            let s = C64::new(0.0, w);
            let a = sys.eval(s)[(0, 0)];
            let b = h.eval(s);
            assert!(
                (a - b).norm() <= tol * b.norm().max(1e-300),
                "w = {w}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn benchmark_entries_realise_exactly() {
        let fp = [C64::new(-314.159, 395.841), C64::new(-314.159, -395.841)];
        // H11 and H12 of the benchmark plant: real zeros and poles plus the frame pole pair.
        let entries: [(&[f64], &[f64], f64); 2] = [
            (&[-753.982, -565.487], &[-16.6504, -251.327], 2165.2),
            (&[-18.8496], &[-21.9911, -116.239], 4.5394e6),
        ];
        let real = |r: &[f64]| r.iter().map(|&x| C64::new(x, 0.0)).collect::<Vec<_>>();
        for (zeros, poles, gain) in entries {
            let poles = real(poles).into_iter().chain(fp).collect();
            check_fr(&Zpk::new(real(zeros), poles, gain), 1e-12);
        }
    }

    #[test]
    fn repeated_poles_and_complex_zeros() {
        // S&P example 9.3 plant 200/((10s+1)(0.05s+1)^2) and a notch-like complex zero pair on real poles.
        let g = Zpk::real(&[], &[-0.1, -20.0, -20.0], 200.0 / (10.0 * 0.05 * 0.05));
        check_fr(&g, 1e-12);
        let n = Zpk::new(
            vec![C64::new(-1.0, 5.0), C64::new(-1.0, -5.0)],
            vec![C64::new(-2.0, 0.0), C64::new(-30.0, 0.0)],
            3.0,
        );
        check_fr(&n, 1e-12);
    }

    #[test]
    fn from_tf_roots() {
        let h = Zpk::from_tf(&[22.5, 520.0], &[1.0, 0.01]).unwrap();
        assert!((h.zeros[0].re + 520.0 / 22.5).abs() < 1e-12);
        assert!((h.poles[0].re + 0.01).abs() < 1e-15);
        assert_eq!(h.gain, 22.5);
        check_fr(&h, 1e-13);
    }

    #[test]
    fn matrix_realisation_is_minimal() {
        // Two entries sharing poles in one column: 4 + 4 states reduce to 4 (H11, H21 of the benchmark).
        let fp = [C64::new(-314.159, 395.841), C64::new(-314.159, -395.841)];
        let mk = |k| {
            Zpk::new(
                vec![C64::new(-753.982, 0.0), C64::new(-565.487, 0.0)],
                vec![
                    C64::new(-16.6504, 0.0),
                    C64::new(-251.327, 0.0),
                    fp[0],
                    fp[1],
                ],
                k,
            )
        };
        let sys = tf_matrix_to_ss(&[vec![mk(2165.2)], vec![mk(349.95)]]).unwrap();
        assert_eq!(sys.nstates(), 4);
        let s = C64::new(0.0, 40.0);
        assert!(
            (sys.eval(s)[(1, 0)] - mk(349.95).eval(s)).norm() < 1e-10 * mk(349.95).eval(s).norm()
        );
    }
}
