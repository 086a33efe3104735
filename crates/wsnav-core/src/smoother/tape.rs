//! What the EKF hands a recording smoother: at every step that is not a measurement update (a
//! time update, a frame move, a reset, an inflation, a change of the mean), the running product
//! of the Jacobians since the last stored node; at a run of measurement updates, the state and
//! covariance just before the first and just after the last.
//!
//! A run of updates is the updates between two steps of another kind; the filter makes at most
//! one per measurement pushed (a GNSS epoch's position, or its course and speed, or a yaw
//! window), so the session takes it after each push. A reset (`Ekf::reset_block`) is the step
//! `x' = S x + w`, `S` the identity with the reset rows zeroed and `w` new, independent noise on
//! them: its covariance is exactly what `reset_block` makes, so it is recorded as a step whose
//! Jacobian rows vanish (nothing learnt after it flows back through the reset states).

use nalgebra::{SMatrix, SVector};

use crate::real::Real;

/// A state and its covariance.
pub(crate) type Moment<const N: usize, S = f64> = (SVector<S, N>, SMatrix<S, N, N>);

/// A run of measurement updates: the moment before the first (the prior, and the steps since the
/// last node that led to it), and after the last, once a step of another kind followed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Run<const N: usize, S = f64> {
    pub prior: Moment<N, S>,
    /// The Jacobian of the prior with respect to the last node's posterior.
    pub link: SMatrix<S, N, N>,
    /// The posterior, taken when a step of another kind follows the run; `None` while the
    /// filter's own state still is the posterior.
    pub posterior: Option<Moment<N, S>>,
}

/// The recording hooks of one EKF; see the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Tape<const N: usize, S = f64> {
    /// The Jacobian of the current state with respect to the last node's posterior (or to the
    /// run's posterior, once a run has ended).
    pub link: SMatrix<S, N, N>,
    /// The run of updates since the last node, if any.
    pub run: Option<Run<N, S>>,
    /// An ended run not yet taken, when another has begun since.
    pub done: Option<Run<N, S>>,
    /// A third run began before the first was taken: the node then breaks the chain.
    pub overrun: bool,
}

impl<const N: usize, S: Real> Tape<N, S> {
    /// A tape whose last node is the filter's current state.
    pub fn new() -> Self {
        Self { link: SMatrix::identity(), run: None, done: None, overrun: false }
    }

    /// A step of another kind than an update is about to change the moment `(x, p)`: it ends
    /// a run of updates.
    #[inline]
    pub fn before_motion(&mut self, x: &SVector<S, N>, p: &SMatrix<S, N, N>) {
        if let Some(run) = self.run.as_mut()
            && run.posterior.is_none()
        {
            run.posterior = Some((*x, *p));
            self.link = SMatrix::identity();
        }
    }

    /// A measurement update is about to be applied to the moment `(x, p)`.
    pub fn before_update(&mut self, x: &SVector<S, N>, p: &SMatrix<S, N, N>) {
        match self.run.as_mut() {
            None => {
                self.run = Some(Run { prior: (*x, *p), link: self.link, posterior: None });
                self.link = SMatrix::identity();
            }
            Some(run) if run.posterior.is_some() => {
                if self.done.is_none() {
                    self.done = self.run.take();
                    self.run = Some(Run { prior: (*x, *p), link: self.link, posterior: None });
                } else {
                    // Never made by the filters (a push makes one run); recorded as a break.
                    self.overrun = true;
                    run.posterior = None;
                }
                self.link = SMatrix::identity();
            }
            Some(_) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix5, Vector5};

    #[test]
    fn a_run_is_the_updates_between_other_steps() {
        let mut tape = Tape::<5>::new();
        let (x, p) = (Vector5::repeat(1.0), Matrix5::identity());
        tape.before_motion(&x, &p);
        tape.link[(0, 2)] = 2.0;
        tape.before_update(&x, &p);
        let run = tape.run.unwrap();
        assert!((run.link[(0, 2)] - 2.0).abs() < 1e-15);
        assert_eq!(tape.link, Matrix5::identity());
        tape.before_update(&(x * 2.0), &p);
        assert_eq!(tape.run.unwrap().prior.0, x);
        tape.before_motion(&(x * 3.0), &(p * 0.5));
        assert_eq!(tape.run.unwrap().posterior.unwrap().0, x * 3.0);
        tape.before_update(&(x * 4.0), &p);
        assert_eq!(tape.done.unwrap().posterior.unwrap().0, x * 3.0);
        assert_eq!(tape.run.unwrap().prior.0, x * 4.0);
        assert!(!tape.overrun);
        tape.before_motion(&x, &p);
        tape.before_update(&x, &p);
        assert!(tape.overrun);
    }
}
