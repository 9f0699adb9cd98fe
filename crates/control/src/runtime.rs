//! Allocation-free execution of discrete state-space systems, for real-time loops.
//!
//! `output(u)` evaluates `y = C x + D u` from the committed state and remembers `u`; `commit()`
//! then advances `x <- A x + B u`. This split matches a co-simulation communication point: outputs
//! are a function of the committed state and the current inputs, and a step commits.

use crate::{ControlError, Mat, Result, StateSpace};
use nalgebra::DVector;

/// One discrete system with its state and work buffers.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteBlock {
    a: Mat,
    b: Mat,
    c: Mat,
    d: Mat,
    x: DVector<f64>,
    x_next: DVector<f64>,
    u: DVector<f64>,
    y: DVector<f64>,
}

impl DiscreteBlock {
    pub fn new(sys: &StateSpace) -> Result<Self> {
        if sys.dt.is_none() {
            return Err(ControlError::InvalidParameter(
                "DiscreteBlock needs a discrete system".into(),
            ));
        }
        let (n, m, p) = (sys.nstates(), sys.ninputs(), sys.noutputs());
        Ok(Self {
            a: sys.a.clone(),
            b: sys.b.clone(),
            c: sys.c.clone(),
            d: sys.d.clone(),
            x: DVector::zeros(n),
            x_next: DVector::zeros(n),
            u: DVector::zeros(m),
            y: DVector::zeros(p),
        })
    }

    pub fn ninputs(&self) -> usize {
        self.u.len()
    }

    /// `y = C x + D u` (state unchanged; `u` is kept for [`commit`](Self::commit)).
    pub fn output(&mut self, u: &[f64]) -> &[f64] {
        self.u.copy_from_slice(u);
        self.y.gemv(1.0, &self.c, &self.x, 0.0);
        self.y.gemv(1.0, &self.d, &self.u, 1.0);
        self.y.as_slice()
    }

    /// The output computed by the last [`output`](Self::output) call.
    pub fn last_output(&self) -> &[f64] {
        self.y.as_slice()
    }

    /// `x <- A x + B u` with the input of the last `output` call.
    pub fn commit(&mut self) {
        self.x_next.gemv(1.0, &self.a, &self.x, 0.0);
        self.x_next.gemv(1.0, &self.b, &self.u, 1.0);
        std::mem::swap(&mut self.x, &mut self.x_next);
    }

    pub fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// Restores a state (and the remembered input) saved with [`state`](Self::state) / `input`.
    pub fn set_state(&mut self, x: &[f64], u: &[f64]) -> Result<()> {
        if x.len() != self.x.len() || u.len() != self.u.len() {
            return Err(ControlError::Dimension(
                "DiscreteBlock::set_state: wrong length".into(),
            ));
        }
        self.x.copy_from_slice(x);
        self.u.copy_from_slice(u);
        Ok(())
    }

    pub fn input(&self) -> &[f64] {
        self.u.as_slice()
    }

    pub fn reset(&mut self) {
        self.x.fill(0.0);
        self.u.fill(0.0);
        self.y.fill(0.0);
    }
}

/// A chain of discrete blocks (the output of one drives the next) with an output sign.
#[derive(Debug, Clone, PartialEq)]
pub struct CascadeRuntime {
    blocks: Vec<DiscreteBlock>,
    sign: f64,
    out: Vec<f64>,
}

impl CascadeRuntime {
    pub fn new(blocks: &[StateSpace], sign: f64) -> Result<Self> {
        let blocks: Vec<DiscreteBlock> = blocks
            .iter()
            .map(DiscreteBlock::new)
            .collect::<Result<_>>()?;
        let p = blocks
            .last()
            .ok_or_else(|| ControlError::Dimension("empty cascade".into()))?
            .y
            .len();
        Ok(Self {
            blocks,
            sign,
            out: vec![0.0; p],
        })
    }

    /// Output of the chain for input `u` (no state change).
    pub fn output(&mut self, u: &[f64]) -> &[f64] {
        let (first, rest) = self.blocks.split_first_mut().expect("non-empty");
        first.output(u);
        let mut prev: &DiscreteBlock = first;
        for blk in rest.iter_mut() {
            blk.output(prev.last_output());
            prev = blk;
        }
        for (o, y) in self.out.iter_mut().zip(prev.last_output()) {
            *o = self.sign * y;
        }
        &self.out
    }

    /// Advances every block with the inputs of the last `output` call.
    pub fn commit(&mut self) {
        self.blocks.iter_mut().for_each(DiscreteBlock::commit);
    }

    pub fn blocks(&self) -> &[DiscreteBlock] {
        &self.blocks
    }

    pub fn blocks_mut(&mut self) -> &mut [DiscreteBlock] {
        &mut self.blocks
    }

    pub fn reset(&mut self) {
        self.blocks.iter_mut().for_each(DiscreteBlock::reset);
        self.out.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretize::{Method, c2d};

    #[test]
    fn cascade_runtime_equals_series_simulation() {
        let g1 = c2d(
            &crate::Zpk::real(&[-3.0], &[-1.0, -8.0], 4.0)
                .to_ss()
                .unwrap(),
            0.01,
            Method::Tustin,
        )
        .unwrap();
        let g2 = c2d(
            &crate::Zpk::real(&[-20.0], &[-5.0], 2.0).to_ss().unwrap(),
            0.01,
            Method::Tustin,
        )
        .unwrap();
        let series = g1.series(&g2).unwrap();
        let u: Vec<Vec<f64>> = (0..200).map(|k| vec![(k as f64 * 0.07).sin()]).collect();
        let expected = series.simulate(&u).unwrap();
        let mut rt = CascadeRuntime::new(&[g1, g2], -1.0).unwrap();
        for (uk, yk) in u.iter().zip(&expected) {
            let y = rt.output(uk)[0];
            assert!((y + yk[0]).abs() < 1e-12 * yk[0].abs().max(1.0));
            rt.commit();
        }
    }
}
