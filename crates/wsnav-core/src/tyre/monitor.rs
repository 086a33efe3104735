//! The monitor itself: learning the baseline, the CUSUM of each hypothesis, alarms, reports and
//! observability (see the parent module's docs).

use super::{
    Alarm, Block, CLEAR_NATS, CLIP, CLIPPED_CHI2_MEAN, GATED_REOPEN_M, GATED_REOPEN_S, GATED_UNOBSERVABLE_S,
    M2, OBSERVABLE_AGAIN_S, Phase, RadiiSample, SCALE_BLOCK, SCALE_FORGET, SCALE_MEMORY_BLOCKS,
    SCALE_MIN_BLOCKS, SCALE_RANGE, Sums, TyreConfig, TyreEvent, TyreEventKind, TyreUpdate, V2, WHEELS, Wheel,
    add, cov_from_cd, cov_to_cd, dot, from_cd, hypothesis, inverse, mul, quad, relative, sqrt, sub, to_cd,
};

/// The tyre monitor; see the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TyreMonitor {
    config: TyreConfig,
    /// Radius random walk variance rate per radius (m^2/s).
    process_m2ps: f64,
    /// One equivalent radius: only the mean is observed.
    one_d: bool,
    phase: Phase,
    /// The last reading: stamp, radii and covariance in (mean, difference), speed.
    last: Option<(i64, V2, M2, f64)>,
    /// Reopening the monitor asked for at the last reading, in (mean, difference).
    asked_m2: M2,
    /// Learnt scale of the innovations, (mean, difference), and the samples behind it.
    scale: V2,
    scale_sums: (V2, u32),
    block: Block,
    /// Baseline radii (mean, difference) and its covariance.
    baseline: V2,
    baseline_cov: M2,
    /// Current level of each wheel's radius `[right, left]` (m): the baseline, or lower after
    /// a drop.
    level_m: V2,
    dropped: [bool; 2],
    /// CUSUMs: drops of right, left, both; then rises of the same.
    cusum: [f64; 6],
    windows: [Sums; 6],
    alarm: Option<Alarm>,
    /// Standstill: since when; after a long one, the change window (evidence, observable time).
    standing_since_ns: Option<i64>,
    change_window: Option<(Sums, f64)>,
    /// Driving without observable radii (s), and whether that was reported.
    unobservable_s: f64,
    observable_again_s: f64,
    reported_unobservable: bool,
    /// Speed windows gated in a row for this long (s).
    gated_s: f64,
    /// Rises of wheels that had not dropped, taken as their new baseline.
    rebaselined: u32,
    /// Alarms raised by the filter (speeds gated, radii reopened) rather than the CUSUM, and
    /// alarms dropped silently (their evidence moved no wheel, or did not earn the threshold).
    filter_alarms: u32,
    cancelled: u32,
    /// Filter time (ns) at which it began watching (its baseline learnt).
    watching_since_ns: Option<i64>,
}

impl TyreMonitor {
    /// A monitor with `config`, for a filter whose radii random-walk at
    /// `process_radius_m_per_sqrt_s` ([`Tuning`](crate::Tuning)'s) and that has one equivalent
    /// radius when `equivalent`.
    pub fn new(config: TyreConfig, process_radius_m_per_sqrt_s: f64, equivalent: bool) -> Self {
        Self {
            config,
            process_m2ps: process_radius_m_per_sqrt_s * process_radius_m_per_sqrt_s,
            one_d: equivalent,
            phase: Phase::Settling { observable_s: 0.0, since: None },
            last: None,
            asked_m2: [[0.0; 2]; 2],
            scale: [1.0, 1.0],
            scale_sums: ([0.0, 0.0], 0),
            block: Block::default(),
            baseline: [0.0, 0.0],
            baseline_cov: [[0.0; 2]; 2],
            level_m: [0.0, 0.0],
            dropped: [false; 2],
            cusum: [0.0; 6],
            windows: [Sums::default(); 6],
            alarm: None,
            standing_since_ns: None,
            change_window: None,
            unobservable_s: 0.0,
            observable_again_s: 0.0,
            reported_unobservable: false,
            gated_s: 0.0,
            rebaselined: 0,
            filter_alarms: 0,
            cancelled: 0,
            watching_since_ns: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TyreConfig {
        &self.config
    }

    /// The baseline radii `[right, left]` (m) once learnt.
    pub fn baseline_m(&self) -> Option<[f64; 2]> {
        (self.phase == Phase::Watching).then(|| {
            let (c, d) = (self.baseline[0], self.baseline[1]);
            [c + 0.5 * d, c - 0.5 * d]
        })
    }

    /// The largest CUSUM statistic now (nats; the alarm is at [`TyreConfig::threshold_nats`]).
    pub fn statistic(&self) -> f64 {
        self.cusum.iter().fold(0.0, |m, v| m.max(*v))
    }

    /// The learnt spread of the radius innovations relative to the filter's model, for the mean
    /// radius and for the difference (1 until learnt).
    pub fn scale(&self) -> [f64; 2] {
        self.scale
    }

    /// The CUSUM statistics (nats): drops of the right, the left and both radii, then rises of
    /// the same.
    pub fn statistics(&self) -> [f64; 6] {
        self.cusum
    }

    /// Rises of a wheel that had not dropped (outside a change window), taken silently as its
    /// new baseline (a tyre warming up, a baseline learnt low).
    pub fn rebaselined(&self) -> u32 {
        self.rebaselined
    }

    /// Alarms raised by the filter rather than the CUSUM (its GNSS speeds gated for seconds, its
    /// radii reopened), and alarms of either kind dropped silently: `(raised, dropped)`.
    pub fn quiet_alarms(&self) -> (u32, u32) {
        (self.filter_alarms, self.cancelled)
    }

    /// Watching (the baseline is learnt).
    pub fn watching(&self) -> bool {
        self.phase == Phase::Watching
    }

    /// Since when it watches (filter time, ns); `None` while it still learns its baseline
    /// (3-6 minutes of driving with GNSS: nothing can be reported before).
    pub fn watching_since_ns(&self) -> Option<i64> {
        self.watching_since_ns.filter(|_| self.watching())
    }

    fn level_cd(&self) -> V2 {
        to_cd(&self.level_m)
    }

    /// Take one reading of the filter; see the module docs.
    pub fn push(&mut self, s: &RadiiSample) -> TyreUpdate {
        let mut update = TyreUpdate::default();
        let finite = s.radii_m.iter().all(|v| v.is_finite())
            && s.covariance_m2.iter().flatten().all(|v| v.is_finite())
            && s.speed_mps.is_finite();
        if !finite {
            return update;
        }
        let x = to_cd(&s.radii_m);
        let mut p = cov_to_cd(&s.covariance_m2);
        if self.one_d {
            p = [[p[0][0], 0.0], [0.0, 0.0]];
        }
        let previous = self.last.replace((s.stamp_ns, x, p, s.speed_mps));
        let asked = core::mem::replace(&mut self.asked_m2, [[0.0; 2]; 2]);
        let Some((t_a, x_a, p_a, v_a)) = previous else { return update };
        let dt_s = (s.stamp_ns.saturating_sub(t_a)) as f64 * 1e-9;
        let moving = s.speed_mps.abs() >= self.config.min_speed_mps && v_a.abs() >= self.config.min_speed_mps;
        self.standstill(s);
        let decel = if dt_s > 0.0 { (v_a.abs() - s.speed_mps.abs()) / dt_s } else { 0.0 };
        let was_gated_s = self.gated_s;
        if s.speed_used {
            self.gated_s = 0.0;
        } else if s.speed_gated || self.gated_s > 0.0 {
            self.gated_s += dt_s;
        }
        if was_gated_s < GATED_REOPEN_S
            && self.gated_s >= GATED_REOPEN_S
            && self.phase == Phase::Watching
            && self.alarm.is_none()
            && s.gnss_used
            && moving
            && !s.wheel_stuck
        {
            // The GNSS speeds have been gated for 20 s while driving: the radii may have moved
            // further than the filter's gate lets it follow (a fast leak, a tyre change). (Not
            // sooner: a GNSS velocity fault of a few seconds would then be taken into the
            // reopened radii.)
            // Reopen the mean radius so that the filter can take them again, and let the
            // evidence from then on say what happened (an alarm without a CUSUM behind it).
            let v = GATED_REOPEN_M * GATED_REOPEN_M;
            update.reopen_m2[2] += v;
            self.asked_m2 = add(&self.asked_m2, &[[v, 0.0], [0.0, 0.0]]);
            self.filter_alarms += 1;
            self.alarm = Some(Alarm {
                sums: Sums::default(),
                observable_s: 0.0,
                reopened: [false, false, true],
                at_stop: self.change_window.is_some(),
                tested: false,
            });
            self.cusum = [0.0; 6];
            self.windows = [Sums::default(); 6];
        }
        let observable = s.gnss_used
            && self.gated_s < GATED_UNOBSERVABLE_S
            && !s.wheel_stuck
            && !s.reopened
            && moving
            && decel <= self.config.max_decel_mps2
            && dt_s > 0.0
            && dt_s <= 2.0;
        self.observability(s, observable, dt_s, &mut update);
        if s.reopened {
            if self.phase == Phase::Watching {
                // Watching, the filter reopened its radii because the GNSS contradicted them: a
                // change too large for its gate (a fast leak, a tyre change). An alarm without a
                // CUSUM behind it: the evidence from now on says what happened, or that it
                // was nothing.
                if self.alarm.is_none() {
                    self.filter_alarms += 1;
                    self.alarm = Some(Alarm {
                        sums: Sums::default(),
                        observable_s: 0.0,
                        reopened: [true; 3],
                        at_stop: self.change_window.is_some(),
                        tested: false,
                    });
                }
            } else {
                // Still learning: what was learnt may rest on what the filter corrected.
                self.phase = Phase::Settling { observable_s: 0.0, since: None };
                self.alarm = None;
            }
            self.cusum = [0.0; 6];
            self.windows = [Sums::default(); 6];
            return update;
        }
        if !observable {
            return update;
        }
        // The interval's information on the radii (module docs), relative to the level.
        let q = self.process_m2ps * dt_s;
        let q_cd: M2 = if self.one_d { [[q, 0.0], [0.0, 0.0]] } else { [[0.5 * q, 0.0], [0.0, 2.0 * q]] };
        let prior = add(&add(&p_a, &q_cd), &asked);
        let (Some(prior_inv), Some(post_inv)) = (inverse(&prior, self.one_d), inverse(&p, self.one_d)) else {
            return update;
        };
        let info = sub(&post_inv, &prior_inv);
        if info[0][0] < 0.0
            || (!self.one_d && (info[1][1] < 0.0 || info[0][0] * info[1][1] < info[0][1] * info[0][1]))
        {
            // Less known than before: not an update (a reset the filter made): skip it.
            return update;
        }
        let innovation = mul(&post_inv, &[x[0] - x_a[0], x[1] - x_a[1]]);
        self.learn_scale(&info, &innovation);
        match self.phase {
            Phase::Settling { observable_s, since } => {
                let sigma_ok = s.covariance_m2[0][0].max(s.covariance_m2[1][1])
                    < self.config.settled_sigma_m * self.config.settled_sigma_m;
                let since = since.unwrap_or(x);
                // Calibrated: the filter's radii have stayed within a quarter of the design
                // drop for the settling time (a filter still converging, however confident,
                // would read as a slow leak).
                self.phase = if !(sigma_ok && self.steady(&x, &since)) {
                    Phase::Settling { observable_s: 0.0, since: Some(x) }
                } else if observable_s + dt_s >= self.config.settle_s {
                    self.scale_sums = ([0.0, 0.0], 0);
                    self.block = Block::default();
                    Phase::Learning { reference: x, sums: Sums::default(), observable_s: 0.0 }
                } else {
                    Phase::Settling { observable_s: observable_s + dt_s, since: Some(since) }
                };
            }
            Phase::Learning { reference, mut sums, observable_s } => {
                if !self.steady(&x, &reference) {
                    self.phase = Phase::Settling { observable_s: 0.0, since: Some(x) };
                    return update;
                }
                let z = relative(&post_inv, &prior_inv, &x, &x_a, &reference);
                sums.add(&info, &z);
                let observable_s = observable_s + dt_s;
                if observable_s < self.config.learn_s {
                    self.phase = Phase::Learning { reference, sums, observable_s };
                } else if let Some((shift, cov)) = self.scaled(&sums).shift(self.one_d) {
                    self.baseline = [reference[0] + shift[0], reference[1] + shift[1]];
                    self.baseline_cov = cov;
                    let b = self.baseline;
                    self.level_m = [b[0] + 0.5 * b[1], b[0] - 0.5 * b[1]];
                    self.phase = Phase::Watching;
                    self.watching_since_ns = Some(s.stamp_ns);
                }
            }
            Phase::Watching => {
                let level = self.level_cd();
                let z = relative(&post_inv, &prior_inv, &x, &x_a, &level);
                self.watch(s, dt_s, &info, &z, &mut update);
            }
        }
        update
    }

    /// Both radii within a quarter of the design drop of where they were (`since`, in (mean,
    /// difference)).
    fn steady(&self, x: &V2, since: &V2) -> bool {
        let limit = 0.25 * self.config.design_drop_m;
        let (dc, dd) = (x[0] - since[0], if self.one_d { 0.0 } else { x[1] - since[1] });
        (dc + 0.5 * dd).abs() < limit && (dc - 0.5 * dd).abs() < limit
    }

    /// The information at the learnt spread `a` per axis: `D I D` and `D^2 z` with
    /// `D = diag(1/sqrt(a))` (a measurement noise `a R` divides both by `a`).
    fn scale_pair(&self, info: &M2, z: &V2) -> (M2, V2) {
        let d = [1.0 / sqrt(self.scale[0]), 1.0 / sqrt(self.scale[1])];
        (
            [
                [info[0][0] * d[0] * d[0], info[0][1] * d[0] * d[1]],
                [info[1][0] * d[1] * d[0], info[1][1] * d[1] * d[1]],
            ],
            [z[0] * d[0] * d[0], z[1] * d[1] * d[1]],
        )
    }

    fn scaled(&self, sums: &Sums) -> Sums {
        let (info, vector) = self.scale_pair(&sums.info, &sums.vector);
        Sums { info, vector, samples: sums.samples }
    }

    /// Learn the innovations' spread per axis from blocks of [`SCALE_BLOCK`] readings, so that
    /// innovations correlated over seconds (a yaw wander the filter reads as a radius) count at
    /// the spread of their sums. While learning, and slowly while watching with no change
    /// suspected; an upper confidence bound of the mean is what is used.
    fn learn_scale(&mut self, info: &M2, innovation: &V2) {
        let quiet = self.alarm.is_none() && self.statistic() < 0.25 * self.config.threshold_nats;
        let learning = matches!(self.phase, Phase::Learning { .. });
        if !(quiet || learning) {
            self.block = Block::default();
            return;
        }
        let axes = if self.one_d { 1 } else { 2 };
        let b = &mut self.block;
        for k in 0..axes {
            b.z[k] += innovation[k];
            b.info[k] += info[k][k];
        }
        b.samples += 1;
        if b.samples < SCALE_BLOCK {
            return;
        }
        let block = core::mem::take(&mut self.block);
        let (sums, n) = &mut self.scale_sums;
        *n = n.saturating_add(1);
        let forget = if learning { 1.0 / f64::from(*n) } else { SCALE_FORGET };
        for ((sum, z), info) in sums.iter_mut().zip(block.z).zip(block.info).take(axes) {
            if info > 0.0 {
                let u2 = (z * z / info).min(CLIP * CLIP) / CLIPPED_CHI2_MEAN;
                *sum += forget * (u2 - *sum);
            }
        }
        if *n >= SCALE_MIN_BLOCKS {
            // The blocks' mean squared innovation has a relative spread of sqrt(2 / n).
            let blocks = f64::from((*n).min(SCALE_MEMORY_BLOCKS));
            let upper = 1.0 + 2.0 * sqrt(2.0 / blocks);
            for (scale, sum) in self.scale.iter_mut().zip(sums.iter()).take(axes) {
                *scale = (sum * upper).clamp(SCALE_RANGE.0, SCALE_RANGE.1);
            }
        }
    }

    /// The design shift along hypothesis `k`: at least the configured drop, and four times the
    /// baseline's uncertainty along it (m).
    fn design(&self, k: usize) -> f64 {
        let w: V2 = match k % 3 {
            0 => [1.0, 0.5],
            1 => [1.0, -0.5],
            _ => [1.0, 0.0],
        };
        let sigma = sqrt(quad(&self.baseline_cov, &w).max(0.0));
        self.config.design_drop_m.max(4.0 * sigma)
    }

    fn watch(&mut self, s: &RadiiSample, dt_s: f64, info: &M2, z: &V2, update: &mut TyreUpdate) {
        let (info_s, z_s) = self.scale_pair(info, z);
        if let Some((sums, observable_s)) = self.change_window.as_mut() {
            sums.add(&info_s, &z_s);
            *observable_s += dt_s;
            if *observable_s >= self.config.change_window_s && self.alarm.is_none() {
                self.change_window = None;
            }
        }
        if let Some(alarm) = self.alarm.as_mut() {
            alarm.sums.add(&info_s, &z_s);
            alarm.observable_s += dt_s;
            self.report(s, update);
            return;
        }
        // Drops and rises of the right, the left and both radii from their level.
        for k in 0..6 {
            let delta = self.design(k);
            let shift = hypothesis(k, delta);
            let a2 = quad(&info_s, &shift);
            if a2 <= 0.0 {
                continue;
            }
            let a = sqrt(a2);
            let u = (dot(&shift, &z_s) / a).clamp(-CLIP, CLIP);
            let next = self.cusum[k] + a * u - 0.5 * a2;
            if next <= 0.0 {
                self.cusum[k] = 0.0;
                self.windows[k] = Sums::default();
            } else {
                self.cusum[k] = next;
                self.windows[k].add(&info_s, &z_s);
            }
        }
        let best = (0..6).max_by(|&a, &b| self.cusum[a].total_cmp(&self.cusum[b])).unwrap_or(0);
        if self.cusum[best] > self.config.threshold_nats {
            let mut alarm = Alarm {
                sums: self.windows[best],
                observable_s: 0.0,
                reopened: [false; 3],
                at_stop: self.change_window.is_some(),
                tested: true,
            };
            self.reopen_for(&mut alarm, best % 3, update);
            self.alarm = Some(alarm);
            self.cusum = [0.0; 6];
            self.windows = [Sums::default(); 6];
        }
    }

    /// Reopen the radius variance along hypothesis `k` (once per wheel set and alarm).
    fn reopen_for(&mut self, alarm: &mut Alarm, k: usize, update: &mut TyreUpdate) {
        if alarm.reopened[k] {
            return;
        }
        alarm.reopened[k] = true;
        let size = alarm
            .sums
            .shift(self.one_d)
            .map_or(self.config.design_drop_m, |(shift, _)| libm::hypot(shift[0], 0.5 * shift[1]));
        let v = {
            let sigma = (2.0 * size).max(0.5e-3);
            sigma * sigma
        };
        let asked: M2 = if self.one_d || k == 2 {
            update.reopen_m2[2] += v;
            // Both together: the mean opens by v (the difference stays).
            [[v, 0.0], [0.0, 0.0]]
        } else {
            update.reopen_m2[k] += v;
            // One wheel: mean v/4, difference v, correlated.
            let sign = if k == 0 { 1.0 } else { -1.0 };
            [[0.25 * v, 0.5 * sign * v], [0.5 * sign * v, v]]
        };
        self.asked_m2 = add(&self.asked_m2, &asked);
    }

    /// Report a pending alarm once the filter has had [`TyreConfig::report_after_s`] of
    /// observable driving to take the new radius and the innovations tell the wheel (or six times
    /// that is up): which of the six hypotheses explains the evidence since the alarm's CUSUM
    /// started best, by its largest log-likelihood ratio.
    fn report(&mut self, s: &RadiiSample, update: &mut TyreUpdate) {
        let Some(mut alarm) = self.alarm else { return };
        let llr: [f64; 6] = core::array::from_fn(|k| {
            if self.one_d && k % 3 != 2 { 0.0 } else { alarm.sums.shift_llr(&hypothesis(k, 1.0)) }
        });
        let best = (0..6).max_by(|&a, &b| llr[a].total_cmp(&llr[b])).unwrap_or(2);
        let second = (0..6).filter(|&k| k != best).map(|k| llr[k]).fold(0.0, f64::max);
        let clear =
            llr[best] - second >= CLEAR_NATS && (alarm.tested || llr[best] >= self.config.threshold_nats);
        self.reopen_for(&mut alarm, best % 3, update);
        self.alarm = Some(alarm);
        let waited = alarm.observable_s;
        if waited < self.config.report_after_s || !(clear || waited >= 6.0 * self.config.report_after_s) {
            return;
        }
        self.alarm = None;
        self.cusum = [0.0; 6];
        self.windows = [Sums::default(); 6];
        // An alarm whose evidence moves no wheel by half the design drop is no change (an alarm
        // raised by gated speeds that the reopened radii explained, say): dropped silently.
        let moved = alarm.sums.shift(self.one_d).map_or(0.0, |(shift, _)| {
            let r = from_cd(&shift);
            r[0].abs().max(if self.one_d { 0.0 } else { r[1].abs() })
        });
        let earned = alarm.tested || llr[best] >= self.config.threshold_nats;
        if moved < 0.5 * self.config.design_drop_m || !earned {
            self.cancelled += 1;
            self.change_window = None;
            return;
        }
        let wheels = WHEELS[best % 3];
        let rise = best >= 3;
        let at_stop = alarm.at_stop || self.change_window.is_some();
        self.change_window = None;
        let now = [s.radii_m[0], s.radii_m[1]];
        let base = from_cd(&self.baseline);
        let base_cov = cov_from_cd(&self.baseline_cov);
        let mut new_baseline = self.level_m;
        for w in 0..2 {
            if !wheels[w] || (self.one_d && w == 1) {
                continue;
            }
            let wheel = match (self.one_d, w) {
                (true, _) => None,
                (false, 0) => Some(Wheel::RearRight),
                (false, _) => Some(Wheel::RearLeft),
            };
            let sigma_m = sqrt(s.covariance_m2[w][w] + base_cov[w][w]);
            let event = |kind, size_m, baseline_m| TyreEvent {
                stamp_ns: s.stamp_ns,
                kind,
                wheel,
                size_m,
                sigma_m,
                baseline_m,
            };
            if at_stop {
                // A new tyre: its radius is the baseline from now on.
                update.events.push(event(
                    TyreEventKind::TyreChanged,
                    now[w] - self.level_m[w],
                    self.level_m[w],
                ));
                self.dropped[w] = false;
                new_baseline[w] = now[w];
            } else if !rise {
                // A wheel whose radius is not half the design drop below its baseline now is
                // not reported (nor taken as dropped): the evidence was a transient the filter
                // did not follow (bumps, a crowned road). In a both-wheels alarm, not by its
                // sigma either (after a one-wheel alarm the sigma is the reopened one's).
                let drop_m = base[w] - now[w];
                let floor =
                    if best % 3 == 2 { (0.5 * self.design(w)).max(sigma_m) } else { 0.5 * self.design(w) };
                if drop_m < floor {
                    continue;
                }
                update.events.push(event(TyreEventKind::RadiusDrop, drop_m, base[w]));
                self.dropped[w] = true;
            } else if self.dropped[w] {
                // Back within the design drop of the baseline: recovered; else the drop was
                // smaller than first read (the filter had overshot): its level, silently.
                self.dropped[w] = base[w] - now[w] > self.design(w);
                if !self.dropped[w] {
                    update.events.push(event(
                        TyreEventKind::RadiusRecovered,
                        now[w] - self.level_m[w],
                        self.level_m[w],
                    ));
                    new_baseline[w] = base[w];
                }
            } else {
                // A rise of a wheel that had not dropped (a tyre warming up): the new level is
                // its baseline, silently.
                new_baseline[w] = now[w];
                self.rebaselined += 1;
            }
            self.level_m[w] = now[w];
        }
        if self.one_d {
            self.level_m[1] = self.level_m[0];
            new_baseline[1] = new_baseline[0];
        }
        // Baselines move only for the wheels that were changed or rose without having dropped.
        let mut b = base;
        for w in 0..2 {
            if wheels[w] && (at_stop || (rise && !self.dropped[w])) {
                b[w] = new_baseline[w];
            }
        }
        self.baseline = to_cd(&b);
    }

    /// Standstills: a long one opens a change window when the car moves off.
    fn standstill(&mut self, s: &RadiiSample) {
        let standing = s.speed_mps.abs() < 0.2;
        match (standing, self.standing_since_ns) {
            (true, None) => self.standing_since_ns = Some(s.stamp_ns),
            (false, Some(since)) => {
                self.standing_since_ns = None;
                let stood_s = 1e-9 * s.stamp_ns.saturating_sub(since) as f64;
                if stood_s >= self.config.change_stop_s
                    && self.phase == Phase::Watching
                    && self.alarm.is_none()
                {
                    self.change_window = Some((Sums::default(), 0.0));
                }
            }
            _ => {}
        }
    }

    /// Driving without observable radii for a while is said once.
    fn observability(&mut self, s: &RadiiSample, observable: bool, dt_s: f64, update: &mut TyreUpdate) {
        if observable {
            self.observable_again_s += dt_s;
            if self.observable_again_s >= OBSERVABLE_AGAIN_S {
                self.unobservable_s = 0.0;
                self.reported_unobservable = false;
            }
            return;
        }
        // Standing, slow and braking are moments of driving; GNSS gone or a wheel stuck while
        // driving are what the monitor cannot see through.
        let driving = s.speed_mps.abs() >= self.config.min_speed_mps;
        if !driving || (s.gnss_used && !s.wheel_stuck && self.gated_s < GATED_UNOBSERVABLE_S) {
            return;
        }
        self.observable_again_s = 0.0;
        self.unobservable_s += dt_s;
        if self.unobservable_s >= self.config.not_observable_after_s && !self.reported_unobservable {
            self.reported_unobservable = true;
            update.events.push(TyreEvent {
                stamp_ns: s.stamp_ns,
                kind: TyreEventKind::RadiiNotObservable,
                wheel: None,
                size_m: f64::NAN,
                sigma_m: f64::NAN,
                baseline_m: f64::NAN,
            });
        }
    }
}
