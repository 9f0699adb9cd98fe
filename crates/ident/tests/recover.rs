//! End to end on analytic systems: the excitation played through the exact zero-order-hold
//! discretisation of a known continuous system, the H1 estimate corrected for the hold, and the
//! fit recover the continuous system.

use marths_control::discretize::{Method, c2d};
use marths_control::{C64, Mat, Zpk};
use marths_ident::excite::{ExcitationSpec, design};
use marths_ident::fit::{Order, fit, fit_common};
use marths_ident::spectral::{estimate, zoh_factor};

const DT: f64 = 1.0 / 1024.0;

/// y_k = C x_k, x_{k+1} = Ad x_k + Bd u_k (x_0 = 0) for the ZOH discretisation of `z`.
fn simulate(z: &Zpk, u: &[f64]) -> Vec<f64> {
    let d = c2d(&z.to_ss().unwrap(), DT, Method::Zoh).unwrap();
    let mut x = Mat::zeros(d.a.nrows(), 1);
    u.iter()
        .map(|&v| {
            let y = (&d.c * &x)[(0, 0)];
            x = &d.a * &x + &d.b * v;
            y
        })
        .collect()
}

fn excitation(n: usize) -> Vec<Vec<f64>> {
    design(&ExcitationSpec {
        inputs: n,
        f_low: 1.0,
        f_high: 150.0,
        amplitude: 1.0,
        duration: 32.0,
        sample_time: DT,
        seed: 11,
    })
    .unwrap()
    .u
}

/// The continuous response the fit sees at the even bins (the excitation's lines).
fn continuous(
    est: &marths_ident::spectral::FrfEstimate,
    i: usize,
    j: usize,
) -> (Vec<f64>, Vec<C64>) {
    est.bins
        .iter()
        .zip(&est.freq_hz)
        .zip(&est.h)
        .filter(|((k, _), _)| *k % 2 == 0)
        .map(|((_, f), h)| {
            let w = std::f64::consts::TAU * f;
            (w, h[(i, j)] / zoh_factor(w, DT))
        })
        .unzip()
}

fn worst_relative(model: &Zpk, truth: &Zpk, w: &[f64]) -> f64 {
    w.iter()
        .map(|&v| {
            let s = C64::new(0.0, v);
            (model.eval(s) - truth.eval(s)).norm() / truth.eval(s).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn first_and_second_order_systems_are_recovered() {
    let tau = std::f64::consts::TAU;
    let first = Zpk::real(&[], &[-tau * 8.0], tau * 8.0 * 1.5);
    let wn = tau * 40.0;
    let second = Zpk::new(
        vec![],
        vec![
            C64::new(-0.3 * wn, wn * (1.0 - 0.09_f64).sqrt()),
            C64::new(-0.3 * wn, -wn * (1.0 - 0.09_f64).sqrt()),
        ],
        wn * wn,
    );
    let u = excitation(1);
    // The aliased terms the hold's correction leaves, sum over k != 0 of
    // H(j(w + k w_s)) w / (H(jw) (w + k w_s)): 1.1 % at 60 Hz for the first-order system (relative
    // degree 1), 5e-5 for the second-order one (relative degree 2).
    for (truth, order, tol) in [
        (first, Order { zeros: 0, poles: 1 }, 2e-2),
        (second, Order { zeros: 0, poles: 2 }, 5e-4),
    ] {
        let y = simulate(&truth, &u[0]);
        let est = estimate(&u, &[y], DT, 2048, 1.0, 60.0).unwrap();
        let (w, h) = continuous(&est, 0, 0);
        // The estimate after the hold's correction: the continuous response up to aliasing.
        let est_err = w
            .iter()
            .zip(&h)
            .map(|(&v, hk)| {
                (hk - truth.eval(C64::new(0.0, v))).norm() / truth.eval(C64::new(0.0, v)).norm()
            })
            .fold(0.0, f64::max);
        assert!(est_err < tol, "estimate error {est_err}");
        let weight: Vec<f64> = h.iter().map(|v| 1.0 / v.norm()).collect();
        let f = fit(&w, &h, &weight, order).unwrap();
        let err = worst_relative(&f.model, &truth, &w);
        assert!(err < tol, "fit error {err}");
        assert_eq!(f.flipped, 0);
    }
}

#[test]
fn two_coupled_inputs_are_separated_and_fitted() {
    let tau = std::f64::consts::TAU;
    // Column j shares its poles; the couplings are a tenth of the diagonal.
    let p1 = vec![C64::new(-tau * 6.0, 0.0), C64::new(-tau * 50.0, 0.0)];
    let p2 = vec![C64::new(-tau * 9.0, 0.0), C64::new(-tau * 70.0, 0.0)];
    let g = [[1.0, 0.12], [0.08, 0.9]];
    let entry = |i: usize, j: usize| {
        let p = if j == 0 { &p1 } else { &p2 };
        let unit = Zpk::new(vec![], p.clone(), 1.0);
        let dc = unit.eval(C64::new(0.0, 0.0)).re;
        Zpk::new(vec![], p.clone(), g[i][j] / dc)
    };
    let u = excitation(2);
    let y: Vec<Vec<f64>> = (0..2)
        .map(|i| {
            let a = simulate(&entry(i, 0), &u[0]);
            let b = simulate(&entry(i, 1), &u[1]);
            a.iter().zip(&b).map(|(x, y)| x + y).collect()
        })
        .collect();
    let est = estimate(&u, &y, DT, 2048, 1.0, 150.0).unwrap();
    for j in 0..2 {
        let (w, h0) = continuous(&est, 0, j);
        let (_, h1) = continuous(&est, 1, j);
        let wt = |h: &[C64]| h.iter().map(|v| 1.0 / v.norm()).collect::<Vec<_>>();
        let f = fit_common(
            &w,
            &[h0.clone(), h1.clone()],
            &[wt(&h0), wt(&h1)],
            &[0, 0],
            2,
        )
        .unwrap();
        for (i, fi) in f.iter().enumerate() {
            let err = worst_relative(&fi.model, &entry(i, j), &w);
            // The design's sign changes leave up to about 2 % of leakage in the estimate at single
            // bins (the unit test of spectral.rs); the fit averages it down to 0.15 % (measured).
            assert!(err < 5e-3, "H{}{}: {err}", i + 1, j + 1);
        }
    }
}
