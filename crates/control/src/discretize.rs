//! Continuous-to-discrete conversion: exact zero-order hold and Tustin (bilinear).

use crate::linalg::{expm, solve};
use crate::{ControlError, Mat, Result, StateSpace};

/// Discretisation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Input held constant over each sample: `Ad = e^{A h}`, `Bd = int_0^h e^{A t} dt B`, exact
    /// for piecewise-constant inputs (computed as one exponential of `[[A, B], [0, 0]] h`).
    Zoh,
    /// Bilinear transform `s = 2/h (z - 1)/(z + 1)`.
    Tustin,
}

/// Discretises a continuous system at sample time `h` seconds.
pub fn c2d(sys: &StateSpace, h: f64, method: Method) -> Result<StateSpace> {
    if sys.dt.is_some() {
        return Err(ControlError::InvalidParameter(
            "c2d: system is already discrete".into(),
        ));
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(ControlError::InvalidParameter(format!(
            "c2d: sample time {h} must be finite and > 0"
        )));
    }
    let (n, m) = (sys.nstates(), sys.ninputs());
    if n == 0 {
        // A static gain is the same gain at any sample time.
        return Ok(sys.clone().with_sample_time(h));
    }
    match method {
        Method::Zoh => {
            let mut big = Mat::zeros(n + m, n + m);
            big.view_mut((0, 0), (n, n)).copy_from(&(&sys.a * h));
            big.view_mut((0, n), (n, m)).copy_from(&(&sys.b * h));
            let e = expm(&big);
            StateSpace::with_dt(
                e.view((0, 0), (n, n)).into_owned(),
                e.view((0, n), (n, m)).into_owned(),
                sys.c.clone(),
                sys.d.clone(),
                Some(h),
            )
        }
        Method::Tustin => {
            // Generalised bilinear transform with alpha = 1/2 (as scipy.signal.cont2discrete):
            // Ad = (I - A h/2)^-1 (I + A h/2), Bd = (I - A h/2)^-1 B h,
            // Cd = C (I - A h/2)^-1, Dd = D + C Bd / 2.
            let id = Mat::identity(n, n);
            let ima = &id - &sys.a * (h / 2.0);
            let ad = solve(
                &ima,
                &(&id + &sys.a * (h / 2.0)),
                "tustin (pole at s = 2/h)",
            )?;
            let bd = solve(&ima, &(&sys.b * h), "tustin")?;
            let cd = solve(&ima.transpose(), &sys.c.transpose(), "tustin")?.transpose();
            let dd = &sys.d + &sys.c * &bd * 0.5;
            StateSpace::with_dt(ad, bd, cd, dd, Some(h))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::C64;

    #[test]
    fn zoh_of_first_order_is_exact() {
        // 1/(s + a): Ad = e^{-a h}, Bd = (1 - e^{-a h}) / a.
        let (a, h) = (3.0, 0.01);
        let sys = StateSpace::new(
            Mat::from_element(1, 1, -a),
            Mat::from_element(1, 1, 1.0),
            Mat::from_element(1, 1, 1.0),
            Mat::zeros(1, 1),
        )
        .unwrap();
        let d = c2d(&sys, h, Method::Zoh).unwrap();
        assert!((d.a[(0, 0)] - (-a * h).exp()).abs() < 1e-15);
        assert!((d.b[(0, 0)] - (1.0 - (-a * h).exp()) / a).abs() < 1e-15);
    }

    #[test]
    fn tustin_maps_frequency_response() {
        // Tustin: H_d(e^{jwh}) = H_c(j (2/h) tan(w h / 2)) exactly.
        let sys = crate::Zpk::real(&[-5.0], &[-1.0, -40.0], 7.0)
            .to_ss()
            .unwrap();
        let h = 1.0 / 1024.0;
        let d = c2d(&sys, h, Method::Tustin).unwrap();
        for w in [0.5, 10.0, 300.0, 3000.0] {
            let wc = 2.0 / h * (w * h / 2.0).tan();
            let hc = sys.eval(C64::new(0.0, wc))[(0, 0)];
            let hd = d.freqresp(w)[(0, 0)];
            assert!((hc - hd).norm() < 1e-12 * hc.norm(), "w = {w}");
        }
    }
}
