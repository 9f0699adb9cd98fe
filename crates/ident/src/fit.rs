//! A continuous-time transfer function fitted to a measured frequency response by
//! Sanathanan-Koerner iterations (Sanathanan and Koerner, "Transfer function synthesis as a ratio
//! of two complex polynomials", IEEE Trans. Automatic Control 8(1), 1963, 56-58).
//!
//! The model is `H(s) = N(x) / D(x)` in the scaled variable `x = s / w_n` (`w_n` the highest
//! fitted frequency, so that the powers of x stay near 1), `D` monic of degree `np`, `N` of
//! degree `nz <= np`. Levy's linearisation `N(x_k) - H_k D(x_k) ~ 0` is solved in the weighted
//! least-squares sense with the weights `w_k / |D_{t-1}(x_k)|` of the previous iterate, so that at
//! convergence the residual is the output error `w_k (N/D - H_k)`. Unstable poles are reflected
//! into the left half plane (`p -> -conj(p)`, which keeps |H(jw)|), and the numerator is then
//! refitted by linear least squares with the poles held: the result is stable by construction.

use crate::{C64, Result, ident_err};
use marths_control::Zpk;
use marths_control::zpk::{poly_eval, roots};
use nalgebra::{DMatrix, DVector};

/// The orders of one entry's model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Order {
    /// Number of zeros (numerator degree).
    pub zeros: usize,
    /// Number of poles (denominator degree).
    pub poles: usize,
}

impl Order {
    /// Parses `P` (P poles, P - 1 zeros) or `Z/P`.
    pub fn parse(text: &str) -> Result<Self> {
        let t = text.trim();
        let num = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| ident_err!("{text:?}: not an order (P, or Z/P with Z <= P)"))
        };
        let order = match t.split_once('/') {
            Some((z, p)) => Order {
                zeros: num(z)?,
                poles: num(p)?,
            },
            None => {
                let p = num(t)?;
                Order {
                    zeros: p.saturating_sub(1),
                    poles: p,
                }
            }
        };
        if order.poles == 0 || order.poles > 20 || order.zeros > order.poles {
            return Err(ident_err!(
                "{text:?}: need 1 to 20 poles and at most as many zeros"
            ));
        }
        Ok(order)
    }
}

/// A fitted entry.
#[derive(Debug, Clone)]
pub struct EntryFit {
    /// The model, s in rad/s.
    pub model: Zpk,
    /// Sanathanan-Koerner iterations done.
    pub iterations: usize,
    /// Poles that were unstable and reflected.
    pub flipped: usize,
    /// Normalised RMS error over the fitted points, `sqrt(sum |H_m - H|^2 / sum |H|^2)`.
    pub nrmse: f64,
}

/// Fits `order` to the response `h[k]` at `w[k]` rad/s with weights `weight[k]` (>= 0).
pub fn fit(w: &[f64], h: &[C64], weight: &[f64], order: Order) -> Result<EntryFit> {
    let mut fits = fit_common(
        w,
        &[h.to_vec()],
        &[weight.to_vec()],
        &[order.zeros],
        order.poles,
    )?;
    Ok(fits.remove(0))
}

/// Fits entries that share their poles (a column of a transfer matrix: one input's dynamics):
/// `h[e][k]` with weights `weight[e][k]`, entry e with `zeros[e]` zeros, all with `poles` poles.
/// The Sanathanan-Koerner step solves for every numerator and the one denominator together;
/// the numerators are then refitted entry by entry with the poles held.
pub fn fit_common(
    w: &[f64],
    h: &[Vec<C64>],
    weight: &[Vec<f64>],
    zeros: &[usize],
    poles: usize,
) -> Result<Vec<EntryFit>> {
    let np = poles;
    let ne = h.len();
    let offsets: Vec<usize> = zeros
        .iter()
        .scan(0, |acc, &z| {
            let o = *acc;
            *acc += z + 1;
            Some(o)
        })
        .collect();
    let nnum: usize = zeros.iter().map(|z| z + 1).sum();
    let unknowns = nnum + np;
    let used: usize = weight
        .iter()
        .map(|wt| wt.iter().filter(|&&v| v > 0.0).count())
        .sum();
    if 2 * used < unknowns + 1 {
        return Err(ident_err!(
            "{used} usable frequency points for {unknowns} coefficients ({zeros:?} zeros, {np} poles)"
        ));
    }
    let wn = w.iter().copied().fold(0.0, f64::max);
    let x: Vec<C64> = w.iter().map(|&v| C64::new(0.0, v / wn)).collect();
    let maxdeg = np.max(zeros.iter().copied().max().unwrap_or(0));
    let xp: Vec<Vec<C64>> = x
        .iter()
        .map(|&xk| {
            let mut v = Vec::with_capacity(maxdeg + 1);
            let mut acc = C64::new(1.0, 0.0);
            for _ in 0..=maxdeg {
                v.push(acc);
                acc *= xk;
            }
            v
        })
        .collect();
    // Denominator coefficients a_0 .. a_{np-1} (ascending; a_np = 1).
    let mut a = vec![0.0; np];
    let mut dprev: Vec<f64> = vec![1.0; w.len()];
    let mut iterations = 0;
    let nk = w.len();
    for it in 0..100 {
        iterations = it + 1;
        let rows = 2 * nk * ne;
        let mut m = DMatrix::<f64>::zeros(rows, unknowns);
        let mut r = DVector::<f64>::zeros(rows);
        for e in 0..ne {
            for k in 0..nk {
                let row = 2 * (e * nk + k);
                let wk = weight[e][k] / dprev[k];
                let mut put = |col: usize, v: C64| {
                    m[(row, col)] = wk * v.re;
                    m[(row + 1, col)] = wk * v.im;
                };
                for (i, &x) in xp[k][..=zeros[e]].iter().enumerate() {
                    put(offsets[e] + i, x);
                }
                for (i, &x) in xp[k][..np].iter().enumerate() {
                    put(nnum + i, -h[e][k] * x);
                }
                let rhs = h[e][k] * xp[k][np] * wk;
                r[row] = rhs.re;
                r[row + 1] = rhs.im;
            }
        }
        let sol = lstsq(&m, &r)?;
        let new_a: Vec<f64> = (0..np).map(|i| sol[nnum + i]).collect();
        let change = new_a
            .iter()
            .zip(&a)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
            / new_a.iter().map(|v| v.abs()).fold(1.0, f64::max);
        a = new_a;
        for k in 0..nk {
            dprev[k] = den_eval(&a, x[k]).norm().max(1e-300);
        }
        if change < 1e-13 && it > 2 {
            break;
        }
    }
    // Poles in x, reflected into the open left half plane.
    let mut den_desc: Vec<f64> = std::iter::once(1.0)
        .chain(a.iter().rev().copied())
        .collect();
    let mut poles_x = roots(&den_desc);
    let mut flipped = 0;
    for p in poles_x.iter_mut() {
        if p.re >= 0.0 {
            flipped += 1;
            *p = C64::new(-p.re.abs().max(1e-6 * p.norm().max(1e-6)), p.im);
        }
    }
    if flipped > 0 {
        den_desc = poly_from_roots(&poles_x);
    }
    let mut out = Vec::with_capacity(ne);
    for e in 0..ne {
        let nz = zeros[e];
        // Numerator with the poles held: weighted linear least squares of N(x_k)/D(x_k) - H_k.
        let mut m = DMatrix::<f64>::zeros(2 * nk, nz + 1);
        let mut r = DVector::<f64>::zeros(2 * nk);
        for k in 0..nk {
            let d = poly_eval(&den_desc, x[k]);
            for i in 0..=nz {
                let v = xp[k][i] / d * weight[e][k];
                m[(2 * k, i)] = v.re;
                m[(2 * k + 1, i)] = v.im;
            }
            let rhs = h[e][k] * weight[e][k];
            r[2 * k] = rhs.re;
            r[2 * k + 1] = rhs.im;
        }
        let b = lstsq(&m, &r)?;
        let num_desc: Vec<f64> = b.iter().rev().copied().collect();
        let zeros_x = roots(&num_desc);
        let lead = num_desc
            .iter()
            .copied()
            .find(|c| *c != 0.0)
            .ok_or_else(|| ident_err!("the fitted numerator is zero"))?;
        let nz_eff = zeros_x.len();
        let model = Zpk::new(
            zeros_x.iter().map(|z| z * wn).collect(),
            poles_x.iter().map(|p| p * wn).collect(),
            lead * wn.powi((np - nz_eff) as i32),
        );
        let (mut e2, mut h2) = (0.0, 0.0);
        for k in 0..nk {
            let hm = model.eval(C64::new(0.0, w[k]));
            e2 += (hm - h[e][k]).norm_sqr();
            h2 += h[e][k].norm_sqr();
        }
        out.push(EntryFit {
            model,
            iterations,
            flipped,
            nrmse: (e2 / h2).sqrt(),
        });
    }
    Ok(out)
}

/// `x^np + sum a_i x^i`.
fn den_eval(a: &[f64], x: C64) -> C64 {
    let mut acc = C64::new(1.0, 0.0);
    for &c in a.iter().rev() {
        acc = acc * x + c;
    }
    acc
}

/// The real monic polynomial (highest power first) with the given roots (conjugate pairs).
fn poly_from_roots(r: &[C64]) -> Vec<f64> {
    let mut p = vec![C64::new(1.0, 0.0)];
    for &z in r {
        let mut q = vec![C64::new(0.0, 0.0); p.len() + 1];
        for (i, c) in p.iter().enumerate() {
            q[i] += c;
            q[i + 1] -= c * z;
        }
        p = q;
    }
    p.iter().map(|c| c.re).collect()
}

/// Least squares by SVD with the columns scaled to unit norm.
fn lstsq(m: &DMatrix<f64>, r: &DVector<f64>) -> Result<DVector<f64>> {
    let scale: Vec<f64> = (0..m.ncols())
        .map(|j| {
            let n = m.column(j).norm();
            if n > 0.0 { 1.0 / n } else { 1.0 }
        })
        .collect();
    let mut ms = m.clone();
    for (j, s) in scale.iter().enumerate() {
        ms.column_mut(j).scale_mut(*s);
    }
    let svd = ms.svd(true, true);
    let sol = svd
        .solve(r, 1e-14)
        .map_err(|e| ident_err!("least squares: {e}"))?;
    Ok(DVector::from_iterator(
        sol.len(),
        sol.iter().zip(&scale).map(|(v, s)| v * s),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n)
            .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64))
            .collect()
    }

    #[test]
    fn order_parses() {
        assert_eq!(Order::parse("4").unwrap(), Order { zeros: 3, poles: 4 });
        assert_eq!(Order::parse("2/4").unwrap(), Order { zeros: 2, poles: 4 });
        assert!(Order::parse("5/4").is_err());
        assert!(Order::parse("x").is_err());
    }

    #[test]
    fn recovers_the_benchmark_h11() {
        // docs/benchmark.md "Control plant": H11 of data/rigs/marths.toml.
        let truth = Zpk::new(
            vec![C64::new(-753.982, 0.0), C64::new(-565.487, 0.0)],
            vec![
                C64::new(-16.6504, 0.0),
                C64::new(-251.327, 0.0),
                C64::new(-314.159, 395.841),
                C64::new(-314.159, -395.841),
            ],
            2165.2,
        );
        let w = grid(300, 1.0, 1500.0);
        let h: Vec<C64> = w.iter().map(|&v| truth.eval(C64::new(0.0, v))).collect();
        let weight: Vec<f64> = h.iter().map(|v| 1.0 / v.norm()).collect();
        let f = fit(&w, &h, &weight, Order { zeros: 2, poles: 4 }).unwrap();
        assert!(f.nrmse < 1e-8, "nrmse {}", f.nrmse);
        assert_eq!(f.flipped, 0);
        assert!((f.model.gain - 2165.2).abs() / 2165.2 < 1e-6);
        let mut p: Vec<f64> = f.model.poles.iter().map(|p| p.re).collect();
        p.sort_by(f64::total_cmp);
        assert!((p[3] + 16.6504).abs() < 1e-5);
    }

    #[test]
    fn common_poles_fit_recovers_a_column() {
        // Two entries of one column: the same poles, different numerators.
        let poles = vec![
            C64::new(-20.0, 0.0),
            C64::new(-150.0, 200.0),
            C64::new(-150.0, -200.0),
        ];
        let a = Zpk::new(vec![], poles.clone(), 9.0e5);
        let b = Zpk::new(vec![C64::new(-40.0, 0.0)], poles, 2.0e3);
        let w = grid(200, 1.0, 1000.0);
        let ha: Vec<C64> = w.iter().map(|&v| a.eval(C64::new(0.0, v))).collect();
        let hb: Vec<C64> = w.iter().map(|&v| b.eval(C64::new(0.0, v))).collect();
        let wa: Vec<f64> = ha.iter().map(|v| 1.0 / v.norm()).collect();
        let wb: Vec<f64> = hb.iter().map(|v| 1.0 / v.norm()).collect();
        let f = fit_common(&w, &[ha, hb], &[wa, wb], &[0, 1], 3).unwrap();
        assert!(
            f[0].nrmse < 1e-9 && f[1].nrmse < 1e-9,
            "{} {}",
            f[0].nrmse,
            f[1].nrmse
        );
        assert!((f[1].model.zeros[0].re + 40.0).abs() < 1e-6);
        assert_eq!(f[0].model.poles, f[1].model.poles);
    }

    #[test]
    fn recovers_a_second_order_system_and_flips_an_unstable_pole() {
        let wn: f64 = 60.0;
        let zeta = 0.2;
        let h_of = |s: C64| C64::new(wn * wn, 0.0) / (s * s + s * 2.0 * zeta * wn + wn * wn);
        let w = grid(200, 0.5, 500.0);
        let h: Vec<C64> = w.iter().map(|&v| h_of(C64::new(0.0, v))).collect();
        let weight = vec![1.0; w.len()];
        let f = fit(&w, &h, &weight, Order { zeros: 0, poles: 2 }).unwrap();
        assert!(f.nrmse < 1e-10, "nrmse {}", f.nrmse);
        // An unstable first-order response: the fit reflects the pole.
        let hu: Vec<C64> = w
            .iter()
            .map(|&v| C64::new(10.0, 0.0) / (C64::new(0.0, v) - 10.0))
            .collect();
        let f = fit(&w, &hu, &weight, Order { zeros: 0, poles: 1 }).unwrap();
        assert_eq!(f.flipped, 1);
        assert!(f.model.poles[0].re < 0.0);
    }
}
