//! Fixed-interval (Rauch-Tung-Striebel) smoothing of a recorded log: the best estimate at every
//! output epoch given the whole drive, the forward pass beside it. Needs the `alloc` feature; the
//! filters themselves stay allocation-free.
//!
//! # What is stored
//! Not every 1 kHz wheel step: a *node* at each run of measurement updates (a GNSS epoch's
//! position, its course and speed, a yaw window) and at each output epoch. A node holds the
//! filter's state and covariance before its updates (the prior), after them (the posterior; an
//! output node has none), and the *link*: the Jacobian of its prior with respect to the previous
//! node's posterior. The EKF records the link as it goes ([`tape`]): the product of the wheel
//! steps' Jacobians (batched by the filter's deferred transition and applied at its flushes),
//! of the frame moves' `J` (`Ekf::transform`), and of the resets. The links keep the form of a
//! wheel step, the identity but for the east, north and yaw rows (a reset zeroes a row's
//! diagonal), so a node stores three rows and a diagonal: about 0.5-0.75 kB for the gyro filter,
//! some 50 MB for an hour at 10 Hz GNSS and 10 Hz output.
//!
//! An output falls between two flushes of the filter's deferred transition: its node takes the
//! moment with the pending steps applied (as [`Filter::ekf`](crate::filter::Filter::ekf) does)
//! and the link continues from there through the inverse of those pending steps, so that the
//! next flush leaves it with exactly the steps after the output. The forward numbers are not
//! changed by recording.
//!
//! # The backward pass
//! From the last node back (eq. numbers of Rauch, Tung and Striebel 1965 in the usual form): with
//! the next node's prior `x-, P-`, its smoothed `xs, Ps`, this node's posterior `x+, P+` and the
//! link `A`, `C = P+ A^T (P-)^-1`, `xs = x+ + C (xs_next - x-)`, `Ps = P+ + C (Ps_next - P-) C^T`
//! (yaw differences wrapped). The gain uses the filter's own prior covariance `P-`, not one
//! rebuilt from `A` and `Q`: the smoother agrees with the forward pass at every node by
//! construction, and at the last node it *is* the forward estimate. Over a run of updates the
//! smoothed state does not change (the prior and posterior are the same state at the same time).
//!
//! # Resets and frame moves
//! A frame move is a step like any other, with `J` in the link: smoothed corrections are carried
//! back into the old frame. A reset (re-acquisition after a long run of gated fixes, a wheel gap,
//! a reopened calibration) replaces some states' errors by new, independent ones: it is the step
//! `x' = S x + w` with `S` the identity with those rows zeroed, whose covariance is exactly what
//! the reset makes. Recorded so, nothing learnt after the reset flows back through the reset
//! states (the smoothing interval is broken for them alone), while the others still smooth
//! across it. An inflation (`Ekf::inflate`, a reopened radius scale or a tyre alert) is process
//! noise: the link is unchanged and the gain is what the larger `P-` makes it. A new EKF (a
//! re-initialisation) starts a new interval.

pub(crate) mod tape;

use alloc::vec::Vec;

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::calibration::Calibration;
use crate::ekf::Ekf;
use crate::error::{Error, Result};
use crate::filter::model::{Heading as _, YAW};
use crate::filter::transition::DeferredTransition;
use crate::filter::{Filter, Model, wrap_angle};
use crate::geo::{EnuFrame, Geodetic};
use crate::session::{Output, StateSnapshot};
use tape::{Moment, Tape};

/// What the smoother kept and what it did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SmootherStats {
    /// Nodes stored (update runs and outputs).
    pub nodes: u64,
    /// Of them, runs of measurement updates.
    pub update_runs: u64,
    /// Outputs recorded.
    pub outputs: u64,
    /// Places where the smoothing interval was broken for every state (a new EKF, a step of an
    /// unexpected form): the smoothed estimate before it does not use what came after.
    pub breaks: u64,
    /// Backward steps whose prior covariance was singular (solved by pseudo-inverse).
    pub singular_priors: u64,
    /// Bytes held (nodes, their numbers and the forward outputs).
    pub bytes: u64,
}

/// How a node's prior follows from the previous node's posterior.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Link {
    /// It does not (the first node, a new EKF): the chain starts again here.
    Break,
    /// Through the stored Jacobian.
    Steps,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    /// Offset of its numbers in `values`: prior state, prior covariance (packed upper triangle),
    /// then the link (three rows and the rest's diagonal) when `link == Steps`, then the
    /// posterior's state and covariance when `posterior`.
    at: usize,
    link: Link,
    posterior: bool,
}

/// A forward output, the node it was taken at, and where it lies.
#[derive(Clone, Copy, Debug)]
struct Mark {
    node: usize,
    output: Output,
    /// Index in `frames` of the filter's frame then.
    frame: usize,
    /// The output's height in that frame (m): where the smoothed position is placed.
    up_m: f64,
}

/// The smoothed run: smoothed and forward outputs, one of each per output epoch, and the drive's
/// calibration from the smoothed states.
#[derive(Clone, Debug, PartialEq)]
pub struct Smoothed {
    /// The smoothed estimate at each output epoch, as the forward [`Output`]s are (east and north
    /// in the output frame, the geodetic position, the full state and its covariance diagonal).
    /// Speed and yaw rate are the forward pass's (wheel rates at its radii); `nis` is `None`.
    pub outputs: Vec<Output>,
    /// The smoothed covariance of `[east, north, yaw]` at each output (m^2, m rad, rad^2; east
    /// and north in the filter's frame then, whose axes turn from the output frame's by well under
    /// a milliradian within the 2 km it spans).
    pub pose_covariances: Vec<[[f64; 3]; 3]>,
    /// The forward outputs, as the session returned them.
    pub forward: Vec<Output>,
    /// The drive's calibration: the mean over the output epochs of the smoothed radii and gyro
    /// states, with the mean of their smoothed covariances (which bounds the variance of the
    /// mean); stamped at the last output.
    pub calibration: Option<Calibration>,
    /// What the smoother kept.
    pub stats: SmootherStats,
}

/// The recorder of a forward pass and its backward pass; see the module docs. A
/// [`Session`](crate::session::Session) feeds it once smoothing is enabled.
#[derive(Clone, Debug)]
pub(crate) struct Smoother {
    n: usize,
    nodes: Vec<Node>,
    values: Vec<f64>,
    marks: Vec<Mark>,
    frames: Vec<EnuFrame>,
    stats: SmootherStats,
}

const fn packed_len(n: usize) -> usize {
    n * (n + 1) / 2
}

fn push_moment<const N: usize>(values: &mut Vec<f64>, (x, p): &Moment<N>) {
    values.extend(x.iter());
    for i in 0..N {
        for j in i..N {
            values.push(p[(i, j)]);
        }
    }
}

fn read_moment<const N: usize>(values: &[f64]) -> Moment<N> {
    let x = SVector::<f64, N>::from_fn(|i, _| values[i]);
    let mut p = SMatrix::<f64, N, N>::zeros();
    let mut k = N;
    for i in 0..N {
        for j in i..N {
            p[(i, j)] = values[k];
            p[(j, i)] = values[k];
            k += 1;
        }
    }
    (x, p)
}

/// Three rows and the diagonal below them, when the link has that form.
fn push_link<const N: usize>(values: &mut Vec<f64>, link: &SMatrix<f64, N, N>) -> bool {
    let lower_is_diagonal = (3..N).all(|i| (0..N).all(|j| i == j || link[(i, j)] == 0.0));
    if !lower_is_diagonal || !link.iter().all(|v| v.is_finite()) {
        return false;
    }
    for i in 0..3.min(N) {
        values.extend(link.row(i).iter());
    }
    values.extend((3..N).map(|i| link[(i, i)]));
    true
}

fn read_link<const N: usize>(values: &[f64]) -> SMatrix<f64, N, N> {
    let mut a = SMatrix::<f64, N, N>::zeros();
    let rows = 3.min(N);
    for i in 0..rows {
        for j in 0..N {
            a[(i, j)] = values[i * N + j];
        }
    }
    for i in rows..N {
        a[(i, i)] = values[rows * N + i - rows];
    }
    a
}

const fn link_len(n: usize) -> usize {
    if n < 3 { n * n } else { 3 * n + n - 3 }
}

fn symmetrise<const N: usize>(m: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let mean = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = mean;
            m[(j, i)] = mean;
        }
    }
}

/// `P^-1 B` for a symmetric positive semi-definite `P`, through the Cholesky factor of `P`
/// scaled to a unit diagonal (the states' variances span twenty orders of magnitude). A state
/// without variance is left out (the gain has nothing to give it); a `P` that is singular
/// otherwise gets a small ridge. The flag says whether either was needed.
fn solve_spd<const N: usize>(p: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, N>) -> (SMatrix<f64, N, N>, bool) {
    let d = SVector::<f64, N>::from_fn(|i, _| {
        let v = p[(i, i)];
        if v > 0.0 && v.is_finite() { 1.0 / libm::sqrt(v) } else { 0.0 }
    });
    let mut scaled = SMatrix::<f64, N, N>::from_fn(|i, j| p[(i, j)] * d[i] * d[j]);
    let mut singular = false;
    for i in 0..N {
        if d[i] == 0.0 {
            scaled[(i, i)] = 1.0;
            singular = true;
        }
    }
    let rhs = SMatrix::<f64, N, N>::from_fn(|i, j| b[(i, j)] * d[i]);
    for ridge in [0.0, 1e-12, 1e-9, 1e-6, 1e-3] {
        let mut m = scaled;
        for i in 0..N {
            m[(i, i)] += ridge;
        }
        if let Some(chol) = Cholesky::new(m) {
            let y = chol.solve(&rhs);
            return (SMatrix::from_fn(|i, j| y[(i, j)] * d[i]), singular || ridge > 0.0);
        }
    }
    (SMatrix::zeros(), true)
}

impl Smoother {
    /// An empty recorder for a filter of `n` states.
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            nodes: Vec::new(),
            values: Vec::new(),
            marks: Vec::new(),
            frames: Vec::new(),
            stats: SmootherStats::default(),
        }
    }

    /// What it kept so far.
    pub(crate) fn stats(&self) -> SmootherStats {
        SmootherStats {
            bytes: (self.values.capacity() * core::mem::size_of::<f64>()
                + self.nodes.capacity() * core::mem::size_of::<Node>()
                + self.marks.capacity() * core::mem::size_of::<Mark>()) as u64,
            ..self.stats
        }
    }

    fn push_node<const N: usize>(
        &mut self,
        prior: &Moment<N>,
        link: Option<&SMatrix<f64, N, N>>,
        posterior: Option<&Moment<N>>,
    ) {
        let at = self.values.len();
        push_moment(&mut self.values, prior);
        let link = match link {
            Some(a) if !self.nodes.is_empty() && push_link(&mut self.values, a) => Link::Steps,
            _ => Link::Break,
        };
        if link == Link::Break {
            self.stats.breaks += u64::from(!self.nodes.is_empty());
        }
        if let Some(m) = posterior {
            push_moment(&mut self.values, m);
            self.stats.update_runs += 1;
        }
        self.nodes.push(Node { at, link, posterior: posterior.is_some() });
        self.stats.nodes += 1;
    }

    /// The filter's moment now, with its pending wheel steps applied (on a copy, as
    /// [`Filter::ekf`] does), and the inverse of their transition. `now` is the mean with the
    /// wheel steps the filter has summed but not yet propagated (the pending batch holds them).
    fn moment_now<const N: usize, M: Model>(
        ekf: &Ekf<N>,
        pending: Option<&DeferredTransition<N, f64, M>>,
        now: Option<SVector<f64, N>>,
    ) -> Option<(Ekf<N>, Option<SMatrix<f64, N, N>>)> {
        let mut copy = ekf.clone();
        if let Some(x) = now {
            copy.set_state(&x).ok()?;
        }
        let inverse = match pending {
            Some(d) => {
                d.apply(&mut copy).ok()?;
                Some(d.inverse(copy.state())?)
            }
            None => None,
        };
        Some((copy, inverse))
    }

    /// After each push: store the run of updates the filter made, once a step of another kind
    /// has ended it (a GNSS epoch's fix and velocity are one run), or now when `force`; start
    /// recording on a new EKF.
    pub(crate) fn observe<const N: usize, M: Model>(&mut self, filter: &mut Filter<N, M>, force: bool) {
        let Some((ekf, pending, now)) = filter.tape_parts() else { return };
        let Some(tape) = ekf.tape.as_mut() else {
            // A new EKF: a node that starts the chain, then record from it.
            let Some((copy, inverse)) = Self::moment_now(ekf, pending.as_ref(), now) else { return };
            let mut tape = Tape::new();
            if let Some(inv) = inverse {
                tape.link = inv;
            }
            ekf.tape = Some(alloc::boxed::Box::new(tape));
            self.push_node::<N>(&(*copy.state(), *copy.covariance()), None, None);
            return;
        };
        let broken = core::mem::take(&mut tape.overrun);
        if let Some(done) = tape.done.take() {
            let posterior = done.posterior.unwrap_or((*ekf.state(), *ekf.covariance()));
            self.push_node::<N>(&done.prior, Some(&done.link), Some(&posterior));
        }
        let Some(tape) = ekf.tape.as_mut() else { return };
        let ended = tape.run.is_some_and(|r| r.posterior.is_some());
        if !(ended || force || broken) {
            return;
        }
        let Some(run) = tape.run.take() else { return };
        let posterior = run.posterior.unwrap_or((*ekf.state(), *ekf.covariance()));
        let link = (!broken).then_some(&run.link);
        self.push_node::<N>(&run.prior, link, Some(&posterior));
    }

    /// At each forward output (after [`Smoother::observe`] of the same push).
    pub(crate) fn mark<const N: usize, M: Model>(&mut self, filter: &mut Filter<N, M>, output: &Output) {
        self.observe(filter, true);
        let Some(frame) = filter.frame().copied() else { return };
        let Some((ekf, pending, now)) = filter.tape_parts() else { return };
        let Some((copy, inverse)) = Self::moment_now(ekf, pending.as_ref(), now) else {
            return;
        };
        let Some(link) = copy.tape.as_ref().map(|t| t.link) else { return };
        if let Some(tape) = ekf.tape.as_mut() {
            tape.link = inverse.unwrap_or_else(SMatrix::identity);
        }
        self.push_node::<N>(&(*copy.state(), *copy.covariance()), Some(&link), None);
        if self.frames.last() != Some(&frame) {
            self.frames.push(frame);
        }
        let up_m = frame.enu_from_geodetic(&output.position).z;
        self.marks.push(Mark {
            node: self.nodes.len() - 1,
            output: *output,
            frame: self.frames.len() - 1,
            up_m,
        });
        self.stats.outputs += 1;
    }

    fn node_moments<const N: usize>(
        &self,
        node: &Node,
    ) -> (Moment<N>, Option<SMatrix<f64, N, N>>, Moment<N>) {
        let v = &self.values[node.at..];
        let prior = read_moment::<N>(v);
        let mut at = N + packed_len(N);
        let link = (node.link == Link::Steps).then(|| {
            let a = read_link::<N>(&v[at..]);
            at += link_len(N);
            a
        });
        let posterior = if node.posterior { read_moment::<N>(&v[at..]) } else { prior };
        (prior, link, posterior)
    }

    /// The backward pass: the smoothed moment at every output, in order.
    fn backward<const N: usize>(&self) -> Result<(Vec<Moment<N>>, u64)> {
        if self.n != N {
            return Err(Error::InvalidConfig {
                field: "smoother",
                reason: "state size differs from the filter's",
            });
        }
        let mut out: Vec<Moment<N>> = Vec::with_capacity(self.marks.len());
        let mut marks = self.marks.iter().rev().peekable();
        let mut singular = 0;
        // The next node's prior, link and smoothed moment.
        let mut next: Option<(Moment<N>, Option<SMatrix<f64, N, N>>, Moment<N>)> = None;
        for (index, node) in self.nodes.iter().enumerate().rev() {
            let (prior, link, posterior) = self.node_moments::<N>(node);
            let smoothed = match next {
                Some(((x_prior, p_prior), Some(a), (xs, ps))) => {
                    let (x, p) = posterior;
                    // C = P+ A^T (P-)^-1 = ((P-)^-1 A P+)^T.
                    let (y, was_singular) = solve_spd(&p_prior, &(a * p));
                    singular += u64::from(was_singular);
                    let c = y.transpose();
                    let mut dx = xs - x_prior;
                    if N > YAW {
                        dx[YAW] = wrap_angle(dx[YAW]);
                    }
                    let mut x_s = x + c * dx;
                    if N > YAW {
                        x_s[YAW] = wrap_angle(x_s[YAW]);
                    }
                    let mut p_s = p + c * (ps - p_prior) * c.transpose();
                    symmetrise(&mut p_s);
                    if !(x_s.iter().all(|v| v.is_finite()) && p_s.iter().all(|v| v.is_finite())) {
                        return Err(Error::Numerical { step: "smoother backward pass" });
                    }
                    (x_s, p_s)
                }
                _ => posterior,
            };
            while let Some(m) = marks.next_if(|m| m.node == index) {
                let _ = m;
                out.push(smoothed);
            }
            next = Some((prior, link, smoothed));
        }
        out.reverse();
        Ok((out, singular))
    }

    /// Smooth what was recorded, for a filter of model `M` (its `N` states).
    pub(crate) fn smooth<const N: usize, M: Model>(
        &self,
        vehicle: crate::calibration::VehicleId,
    ) -> Result<Smoothed> {
        let (moments, singular) = self.backward::<N>()?;
        let output_frame = self.marks.first().map(|m| EnuFrame::new(m.output.origin));
        let mut outputs = Vec::with_capacity(moments.len());
        let mut pose_covariances = Vec::with_capacity(moments.len());
        let mut sum: Option<Moment<N>> = None;
        for (mark, (x, p)) in self.marks.iter().zip(&moments) {
            let frame = &self.frames[mark.frame];
            let position: Geodetic = frame.geodetic_from_enu(&nalgebra::Vector3::new(x[0], x[1], mark.up_m));
            let (east_m, north_m) = match output_frame {
                Some(of) if of != *frame => {
                    let enu = of.enu_from_geodetic(&position);
                    (enu.x, enu.y)
                }
                _ => (x[0], x[1]),
            };
            let (radius_right_m, radius_left_m) = crate::filter::model::radii::<M, N, _>(x);
            let scale_bias = M::Heading::scale_and_bias(x, M::HEADING);
            let mut estimate = mark.output.estimate;
            estimate.east_m = east_m;
            estimate.north_m = north_m;
            estimate.yaw_rad = wrap_angle(x[YAW]);
            estimate.radius_left_m = radius_left_m;
            estimate.radius_right_m = radius_right_m;
            estimate.gyro_scale = scale_bias.map(|s| s.0);
            estimate.gyro_bias_radps = scale_bias.map(|s| s.1);
            estimate.sigma_east_north_m = [libm::sqrt(p[(0, 0)].max(0.0)), libm::sqrt(p[(1, 1)].max(0.0))];
            estimate.sigma_yaw_rad = libm::sqrt(p[(YAW, YAW)].max(0.0));
            estimate.track_and_sigma_m =
                crate::filter::model::track_index::<M>().map(|i| (x[i], libm::sqrt(p[(i, i)].max(0.0))));
            let variances = SVector::<f64, N>::from_fn(|i, _| p[(i, i)]);
            outputs.push(Output {
                estimate,
                position,
                origin: mark.output.origin,
                nis: None,
                state: StateSnapshot::from_slices(x.as_slice(), variances.as_slice()),
            });
            pose_covariances.push(core::array::from_fn(|i| {
                core::array::from_fn(|j| if i < N && j < N { p[(i, j)] } else { 0.0 })
            }));
            let s = sum.get_or_insert((SVector::zeros(), SMatrix::zeros()));
            s.0 += x;
            s.1 += p;
        }
        let calibration = sum.map(|(xs, ps)| {
            let k = moments.len() as f64;
            let stamp_ns = self.marks.last().map_or(0, |m| m.output.estimate.stamp_ns);
            crate::filter::calibration_of::<M, N, _>(vehicle, stamp_ns, &(xs / k), &(ps / k))
        });
        Ok(Smoothed {
            outputs,
            pose_covariances,
            forward: self.marks.iter().map(|m| m.output).collect(),
            calibration,
            stats: SmootherStats { singular_priors: singular, ..self.stats() },
        })
    }
}
