//! The service: one MQTT connection (QoS 1, a persistent session, manual acknowledgements), the
//! vehicles spread over shard tasks by a hash of their id, a [`Store`] written every
//! `snapshot_interval_s` and at shutdown.
//!
//! The guarantee, and how it is kept: a batch is acknowledged to the broker only once a snapshot
//! containing it is committed to the store **and** every estimate and event it gave has been
//! acknowledged by the broker. Until then the broker holds it, and redelivers it to the next
//! connection of this client id after a crash. After a restart each vehicle is restored from its
//! snapshot, whose `last_seq` says which batches it already contains: those are skipped
//! (acknowledged without being applied). So every batch is applied exactly once to the state
//! that survives; the estimates of the batches between the last commit and a crash are
//! published again, identical (the restored session continues bit for bit).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use rumqttc::{AsyncClient, Event, EventLoop, MqttOptions, Packet, Publish, QoS};
use tokio::sync::{mpsc, oneshot};

use crate::config::{ServiceConfig, broker_address};
use crate::payload::{self, event_json};
use crate::store::{Store, VehicleRecord};
use crate::vehicle::{Applied, Opened, Out, PackBuffers, Packed, StoredPacked, Template, Vehicle};

/// The health topic.
pub const HEALTH_TOPIC: &str = "wsnav/health";

/// Counters, shared by the tasks.
#[derive(Debug, Default)]
pub struct Metrics {
    /// Messages received on `wsnav/+/in`.
    pub messages_in: AtomicU64,
    /// Batches applied.
    pub applied: AtomicU64,
    /// Batches skipped: already applied (redelivered after a restart, or sent twice).
    pub duplicates: AtomicU64,
    /// Batches whose sequence number jumped (a gap: batches missing or reordered upstream).
    pub gaps: AtomicU64,
    /// Payloads dropped as malformed.
    pub malformed: AtomicU64,
    /// Text lines (candump, NMEA) that gave nothing.
    pub bad_lines: AtomicU64,
    /// Estimates published.
    pub estimates_out: AtomicU64,
    /// Tyre events published.
    pub events_out: AtomicU64,
    /// QoS 1 messages handed to the client, and the broker's acknowledgements of them.
    pub published: AtomicU64,
    /// The broker's PUBACKs.
    pub broker_acks: AtomicU64,
    /// Vehicles opened from a snapshot, warm, cold.
    pub restored: AtomicU64,
    /// Opened warm.
    pub warm: AtomicU64,
    /// Opened cold.
    pub cold: AtomicU64,
    /// Vehicles dropped from memory after being idle.
    pub evicted: AtomicU64,
    /// Store transactions committed, and records written.
    pub commits: AtomicU64,
    /// Records written.
    pub records_written: AtomicU64,
    /// Store errors.
    pub store_errors: AtomicU64,
    /// Batches received and not yet acknowledged.
    pub unacked: AtomicU64,
    /// Reconnections to the broker.
    pub reconnects: AtomicU64,
    /// Vehicles in memory.
    pub vehicles: AtomicUsize,
    /// Publication-to-application lags (µs) since the last health report.
    lags_us: Mutex<Vec<u32>>,
    /// Receipt-to-application waits (µs: in a shard's inbox, and applying) since the last
    /// health report: the service's own share of the lag.
    waits_us: Mutex<Vec<u32>>,
}

/// What the tasks share.
struct Shared {
    template: Template,
    config: ServiceConfig,
    client: AsyncClient,
    store: std::sync::mpsc::Sender<StoreReq>,
    metrics: Arc<Metrics>,
}

/// The vehicle id of a `wsnav/<vehicle>/in` topic.
pub fn vehicle_of(topic: &str) -> Option<&str> {
    let rest = topic.strip_prefix("wsnav/")?;
    let (vehicle, tail) = rest.split_once('/')?;
    (tail == "in" && !vehicle.is_empty()).then_some(vehicle)
}

fn now_unix_ns() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
}

/// The resident memory of this process (KiB), from /proc (Linux); 0 elsewhere.
pub fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn shard_of(vehicle: &str, shards: usize) -> usize {
    // FNV-1a: the same vehicle always goes to the same shard.
    let h = vehicle
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    (h % shards as u64) as usize
}

/// Runs the service until `stop` resolves (SIGTERM), then snapshots every vehicle, acknowledges
/// what is committed and disconnects.
///
/// # Panics
/// When a lock is poisoned (a task panicked).
pub async fn run(
    config: ServiceConfig,
    store: Box<dyn Store>,
    stop: impl std::future::Future<Output = ()> + Send,
) -> Result<Arc<Metrics>> {
    let template = Template::new(&config)?;
    let (host, port) = broker_address(&config.service.broker)?;
    let mut options = MqttOptions::new(config.service.client_id.clone(), host, port);
    options
        .set_clean_session(false)
        .set_manual_acks(true)
        .set_keep_alive(Duration::from_secs(10))
        .set_inflight(1000)
        .set_max_packet_size(1 << 20, 1 << 20);
    let (client, eventloop) = AsyncClient::new(options, 10_000);
    let metrics = Arc::new(Metrics::default());
    let (store_tx, store_rx) = std::sync::mpsc::channel();
    let store_thread = std::thread::Builder::new()
        .name("wsnav-store".into())
        .spawn(move || store_thread(store, &store_rx))
        .context("the store's thread")?;
    let shared = Arc::new(Shared {
        template,
        config: config.clone(),
        client: client.clone(),
        store: store_tx,
        metrics: Arc::clone(&metrics),
    });
    let filter = if config.service.shared_group.is_empty() {
        "wsnav/+/in".to_owned()
    } else {
        format!("$share/{}/wsnav/+/in", config.service.shared_group)
    };
    let mut senders = Vec::new();
    let mut shards = Vec::new();
    for i in 0..config.service.shards {
        let (tx, rx) = mpsc::unbounded_channel();
        senders.push(tx);
        let s = Shard::new(Arc::clone(&shared));
        shards.push(tokio::spawn(async move { s.run(rx, i).await }));
    }
    // The shards' inboxes; taken away at shutdown (the shards see their channel close).
    let senders = Arc::new(Mutex::new(Some(senders)));
    let net =
        tokio::spawn(network(eventloop, client.clone(), Arc::clone(&senders), filter, Arc::clone(&metrics)));
    let health = tokio::spawn(health(Arc::clone(&shared)));
    eprintln!(
        "wsnav-serve: filter {} for every vehicle, broker {}, store {}, snapshots every {} s",
        config.kind.name(),
        config.service.broker,
        config.service.store.display(),
        config.service.snapshot_interval_s
    );
    stop.await;
    eprintln!("wsnav-serve: stopping: snapshotting every vehicle");
    senders.lock().expect("senders lock").take();
    for s in shards {
        s.await.context("a shard task")??;
    }
    health.abort();
    let _ = health.await;
    // The store's thread ends when the last sender goes (every commit is done).
    drop(shared);
    let _ = tokio::task::spawn_blocking(move || store_thread.join()).await;
    let _ = client.disconnect().await;
    let _ = tokio::time::timeout(Duration::from_secs(5), net).await;
    report(&metrics, "stopped");
    Ok(metrics)
}

type Inboxes = Arc<Mutex<Option<Vec<mpsc::UnboundedSender<(Instant, Publish)>>>>>;

/// The MQTT event loop: publishes to the shards, PUBACKs counted, reconnection. `poll` is never
/// cancelled (a poll dropped half-way can lose a packet it had taken on): the loop ends on our
/// own DISCONNECT.
async fn network(
    mut eventloop: EventLoop,
    client: AsyncClient,
    senders: Inboxes,
    filter: String,
    metrics: Arc<Metrics>,
) {
    let mut connected_once = false;
    loop {
        match eventloop.poll().await {
            Ok(Event::Incoming(Packet::Publish(p))) => {
                let guard = senders.lock().expect("senders lock");
                let Some(tx) = guard.as_ref() else { continue }; // stopping: left unacked, redelivered
                metrics.messages_in.fetch_add(1, Relaxed);
                metrics.unacked.fetch_add(1, Relaxed);
                let shard = vehicle_of(&p.topic).map_or(0, |v| shard_of(v, tx.len()));
                let _ = tx[shard].send((Instant::now(), p));
            }
            Ok(Event::Incoming(Packet::PubAck(_))) => {
                metrics.broker_acks.fetch_add(1, Relaxed);
            }
            Ok(Event::Incoming(Packet::ConnAck(c))) => {
                let connected_once_before = connected_once;
                if connected_once {
                    metrics.reconnects.fetch_add(1, Relaxed);
                }
                connected_once = true;
                eprintln!("wsnav-serve: connected (session present: {})", c.session_present);
                if !c.session_present && connected_once_before {
                    // The broker lost our session, and with it the estimates it had not
                    // acknowledged: they are gone; stop waiting for their acknowledgements.
                    eprintln!("wsnav-serve: the broker lost the session: unacknowledged estimates are lost");
                    metrics.broker_acks.store(metrics.published.load(Relaxed), Relaxed);
                }
                let (client, filter) = (client.clone(), filter.clone());
                tokio::spawn(async move {
                    if let Err(e) = client.subscribe(filter, QoS::AtLeastOnce).await {
                        eprintln!("wsnav-serve: subscribe: {e}");
                    }
                });
            }
            Ok(Event::Outgoing(rumqttc::Outgoing::Disconnect)) => break,
            Ok(_) => {}
            Err(e) => {
                if matches!(e, rumqttc::ConnectionError::RequestsDone) {
                    break;
                }
                eprintln!("wsnav-serve: broker: {e}; reconnecting");
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
        }
    }
}

/// What the store's thread is asked.
enum StoreReq {
    /// A vehicle's record.
    Load(String, oneshot::Sender<Result<Option<VehicleRecord>>>),
    /// Records written in one transaction.
    Save(Vec<(String, Stored)>, oneshot::Sender<Result<usize>>),
}

/// A record to write: a packed vehicle's (decompressed by the store's thread, one at a time), or
/// a live one's.
enum Stored {
    Packed(StoredPacked),
    Record(VehicleRecord),
}

/// The store on a thread of its own: the runtime's two workers never wait for SQLite (nor does
/// `block_in_place` hand a worker's role to a new thread, each with its own stack and malloc
/// arena cache), and a shard goes on applying batches while its snapshots are written.
fn store_thread(mut store: Box<dyn Store>, rx: &std::sync::mpsc::Receiver<StoreReq>) {
    let mut trimmed = Instant::now();
    while let Ok(req) = rx.recv() {
        match req {
            StoreReq::Load(id, reply) => {
                let _ = reply.send(store.load(&id));
            }
            StoreReq::Save(records, reply) => {
                let mut failed = None;
                let mut records = records.into_iter().filter_map(|(id, r)| match r {
                    Stored::Record(r) => Some((id, r)),
                    Stored::Packed(p) => match p.record() {
                        Ok(r) => Some((id, r)),
                        Err(e) => {
                            failed.get_or_insert(anyhow::anyhow!("vehicle {id}: {e:#}"));
                            None
                        }
                    },
                });
                let saved = store.save(&mut records);
                drop(records);
                // The pages freed by the batches, snapshots and estimates of the last second go
                // back to the system (glibc keeps them otherwise, scattered between the packed
                // vehicles): ~1 KiB a vehicle less resident at 1,000 vehicles, for a walk over the
                // free lists a second (docs/service.md).
                if trimmed.elapsed() >= Duration::from_secs(1) {
                    crate::heap::trim();
                    trimmed = Instant::now();
                }
                let _ = reply.send(match failed {
                    Some(e) => Err(e),
                    None => saved,
                });
            }
        }
    }
}

/// A vehicle in memory: packed between its batches (a live session only when it could not be
/// snapshotted).
enum State {
    Packed(Packed),
    Live(Box<Vehicle>),
    /// Being applied to (never seen outside [`Shard::handle`]).
    Taken,
}

struct Held {
    state: State,
    last_seen: Instant,
}

impl Held {
    fn last_seq(&self) -> u64 {
        match &self.state {
            State::Packed(p) => p.last_seq,
            State::Live(v) => v.last_seq,
            State::Taken => 0,
        }
    }

    fn dirty(&self) -> bool {
        match &self.state {
            State::Packed(p) => p.dirty,
            State::Live(v) => v.dirty,
            State::Taken => false,
        }
    }

    fn set_dirty(&mut self, dirty: bool) {
        match &mut self.state {
            State::Packed(p) => p.dirty = dirty,
            State::Live(v) => v.dirty = dirty,
            State::Taken => {}
        }
    }
}

/// A commit under way: its snapshots being written, then its batches acknowledged. It gives back
/// the batches it could not acknowledge, and why.
type Commit = tokio::task::JoinHandle<Result<(), (Vec<Publish>, String)>>;

struct Shard {
    shared: Arc<Shared>,
    vehicles: HashMap<String, Held>,
    /// Received since the last commit began.
    pending: Vec<Publish>,
    outs: Vec<Out>,
    bufs: PackBuffers,
    counted: usize,
}

impl Shard {
    fn new(shared: Arc<Shared>) -> Self {
        Self {
            shared,
            vehicles: HashMap::new(),
            pending: Vec::new(),
            outs: Vec::new(),
            bufs: PackBuffers::default(),
            counted: 0,
        }
    }

    async fn run(mut self, mut rx: mpsc::UnboundedReceiver<(Instant, Publish)>, index: usize) -> Result<()> {
        let period = Duration::from_secs_f64(self.shared.config.service.snapshot_interval_s);
        // Shards write in turn, not all at once.
        let offset = period.mul_f64(index as f64 / self.shared.config.service.shards as f64);
        let mut flush = tokio::time::interval_at(tokio::time::Instant::now() + period + offset, period);
        flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut commit: Option<Commit> = None;
        loop {
            tokio::select! {
                p = rx.recv() => match p {
                    Some((received, p)) => self.handle(p, received).await,
                    None => break,
                },
                r = async { commit.as_mut().expect("a commit").await }, if commit.is_some() => {
                    commit = None;
                    self.committed(r);
                }
                _ = flush.tick(), if commit.is_none() => {
                    commit = self.flush(false, Duration::from_secs(30));
                }
            }
        }
        if let Some(c) = commit.take() {
            self.committed(c.await);
        }
        let ok = match self.flush(true, Duration::from_secs(10)) {
            Some(c) => self.committed(c.await),
            None => true,
        };
        if !ok {
            eprintln!(
                "wsnav-serve: stopping: the broker did not acknowledge every estimate; the last batches stay unacknowledged (redelivered, applied again)"
            );
        }
        Ok(())
    }

    /// A commit ended: on failure its batches wait for the next one, and every vehicle is
    /// written again. False when it failed.
    fn committed(&mut self, r: Result<Result<(), (Vec<Publish>, String)>, tokio::task::JoinError>) -> bool {
        let (mut back, why) = match r {
            Ok(Ok(())) => return true,
            Ok(Err(e)) => e,
            Err(e) => (Vec::new(), format!("the commit task: {e}")),
        };
        eprintln!("wsnav-serve: {why}");
        for h in self.vehicles.values_mut() {
            h.set_dirty(true);
        }
        back.append(&mut self.pending);
        self.pending = back;
        false
    }

    async fn handle(&mut self, mut p: Publish, received: Instant) {
        let m = Arc::clone(&self.shared.metrics);
        let topic = std::mem::take(&mut p.topic);
        let Some(id) = vehicle_of(&topic) else {
            m.malformed.fetch_add(1, Relaxed);
            eprintln!("wsnav-serve: topic {topic}: not wsnav/<vehicle>/in; dropped");
            self.done(p);
            return;
        };
        let batch = match payload::decode(&p.payload) {
            Ok(b) => b,
            Err(e) => {
                m.malformed.fetch_add(1, Relaxed);
                eprintln!(
                    "wsnav-serve: vehicle {id}: malformed payload ({} bytes) dropped: {e}",
                    p.payload.len()
                );
                self.done(p);
                return;
            }
        };
        // Only the packet id is needed to acknowledge it (and the payload would keep the
        // client's read buffer alive).
        drop(std::mem::take(&mut p.payload));
        let mut reuse = None;
        let mut vehicle = match self.vehicles.get_mut(id) {
            Some(held) => {
                held.last_seen = Instant::now();
                if batch.seq <= held.last_seq() {
                    m.duplicates.fetch_add(1, Relaxed);
                    self.done(p);
                    return;
                }
                match std::mem::replace(&mut held.state, State::Taken) {
                    State::Live(v) => v,
                    State::Packed(packed) => match self.shared.template.unpack(id, packed, &mut self.bufs) {
                        Ok((v, held)) => {
                            reuse = Some(held);
                            Box::new(v)
                        }
                        Err(e) => {
                            // (Never seen: the snapshot was made by this process.) Its stored
                            // record opens it again at its next batch; this one is redelivered.
                            m.store_errors.fetch_add(1, Relaxed);
                            eprintln!("wsnav-serve: {e:#}; the vehicle is reopened from the store");
                            self.vehicles.remove(id);
                            self.count();
                            return;
                        }
                    },
                    State::Taken => unreachable!("a vehicle is taken only within handle"),
                }
            }
            None => match self.open(id, batch.drive).await {
                Ok(v) => v,
                Err(e) => {
                    m.malformed.fetch_add(1, Relaxed);
                    eprintln!("wsnav-serve: vehicle {id}: cannot open ({e:#}); dropped");
                    self.done(p);
                    return;
                }
            },
        };
        let last = vehicle.last_seq;
        self.outs.clear();
        let applied = vehicle.apply(&batch, &self.shared.template, &mut self.outs);
        let state = match vehicle.pack(&mut self.bufs, reuse) {
            Ok(packed) => State::Packed(packed),
            Err((v, why)) => {
                eprintln!("wsnav-serve: {why}; kept unpacked");
                State::Live(v)
            }
        };
        if let Some(held) = self.vehicles.get_mut(id) {
            held.state = state;
        } else {
            self.vehicles.insert(id.to_owned(), Held { state, last_seen: Instant::now() });
            self.count();
        }
        match applied {
            Ok(Applied::Duplicate) => {
                m.duplicates.fetch_add(1, Relaxed);
            }
            Ok(Applied::Applied { bad_lines, .. }) => {
                m.applied.fetch_add(1, Relaxed);
                m.bad_lines.fetch_add(bad_lines as u64, Relaxed);
                if last != 0 && batch.seq != last + 1 {
                    m.gaps.fetch_add(1, Relaxed);
                }
                if batch.sent_ns > 0 {
                    let lag = (now_unix_ns() - batch.sent_ns).clamp(0, i64::from(u32::MAX) * 1000) / 1000;
                    if let Ok(mut l) = m.lags_us.lock() {
                        l.push(lag as u32);
                    }
                    if let Ok(mut w) = m.waits_us.lock() {
                        w.push(received.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
                    }
                }
                for out in self.outs.drain(..) {
                    let (topic, body) = match out {
                        Out::Estimate(e) => {
                            m.estimates_out.fetch_add(1, Relaxed);
                            (format!("wsnav/{id}/estimate"), e.to_json())
                        }
                        Out::Event(e) => {
                            m.events_out.fetch_add(1, Relaxed);
                            (format!("wsnav/{id}/events"), event_json(&e, batch.seq))
                        }
                    };
                    if self.shared.client.publish(topic, QoS::AtLeastOnce, false, body).await.is_ok() {
                        m.published.fetch_add(1, Relaxed);
                    }
                }
            }
            Err(e) => {
                m.malformed.fetch_add(1, Relaxed);
                eprintln!("wsnav-serve: vehicle {id}: batch {} dropped: {e}", batch.seq);
            }
        }
        self.done(p);
    }

    /// `p` is dealt with: acknowledged after the next commit.
    fn done(&mut self, p: Publish) {
        self.pending.push(p);
    }

    async fn load(&self, id: &str) -> Result<Option<VehicleRecord>> {
        let (tx, rx) = oneshot::channel();
        self.shared
            .store
            .send(StoreReq::Load(id.to_owned(), tx))
            .map_err(|_| anyhow::anyhow!("the store's thread has ended"))?;
        rx.await.map_err(|_| anyhow::anyhow!("the store's thread has ended"))?
    }

    async fn open(&mut self, id: &str, drive: u32) -> Result<Box<Vehicle>> {
        let record = self.load(id).await?;
        let (vehicle, opened) = self.shared.template.open(id, record, drive)?;
        let m = &self.shared.metrics;
        match opened {
            Opened::Restored => m.restored.fetch_add(1, Relaxed),
            Opened::Warm => m.warm.fetch_add(1, Relaxed),
            Opened::Cold => m.cold.fetch_add(1, Relaxed),
            Opened::RefusedSnapshot(why) => {
                eprintln!("wsnav-serve: vehicle {id}: snapshot refused ({why}); a new session");
                m.cold.fetch_add(1, Relaxed)
            }
        };
        Ok(Box::new(vehicle))
    }

    fn count(&mut self) {
        let n = self.vehicles.len();
        let m = &self.shared.metrics.vehicles;
        if n >= self.counted {
            m.fetch_add(n - self.counted, Relaxed);
        } else {
            m.fetch_sub(self.counted - n, Relaxed);
        }
        self.counted = n;
    }

    /// Starts a commit (none is under way): drops the vehicles idle and already written, takes
    /// the changed vehicles' snapshots and the batches received so far; the commit then waits
    /// until the broker has acknowledged every estimate and event published so far (a snapshot
    /// must not hold a batch whose outputs could still be lost, for after a crash that batch is
    /// skipped, not applied again), writes the snapshots in one transaction and acknowledges
    /// the batches, while the shard goes on applying the next ones. `None`: nothing to do.
    fn flush(&mut self, all: bool, wait: Duration) -> Option<Commit> {
        let m = Arc::clone(&self.shared.metrics);
        if !all {
            let idle = Duration::from_secs_f64(self.shared.config.service.idle_after_s);
            let now = Instant::now();
            let before = self.vehicles.len();
            self.vehicles.retain(|_, h| h.dirty() || now.duration_since(h.last_seen) <= idle);
            m.evicted.fetch_add((before - self.vehicles.len()) as u64, Relaxed);
            self.count();
        }
        let target = m.published.load(Relaxed);
        let mut records = Vec::new();
        for (id, h) in &mut self.vehicles {
            if !h.dirty() {
                continue;
            }
            match &mut h.state {
                State::Packed(p) => records.push((id.clone(), Stored::Packed(p.stored()))),
                State::Live(v) => match v.record(&mut self.bufs.snapshot) {
                    Ok(r) => records.push((id.clone(), Stored::Record(r))),
                    Err(e) => {
                        eprintln!("wsnav-serve: {e:#}");
                        continue;
                    }
                },
                State::Taken => continue,
            }
            h.set_dirty(false);
        }
        let pending = std::mem::take(&mut self.pending);
        if records.is_empty() && pending.is_empty() {
            return None;
        }
        let (store, client) = (self.shared.store.clone(), self.shared.client.clone());
        Some(tokio::spawn(async move {
            let deadline = Instant::now() + wait;
            while m.broker_acks.load(Relaxed) < target {
                if Instant::now() > deadline {
                    return Err((
                        pending,
                        format!(
                            "the broker has not acknowledged every estimate within {wait:?}; snapshot postponed"
                        ),
                    ));
                }
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
            if !records.is_empty() {
                let (tx, rx) = oneshot::channel();
                let saved = match store.send(StoreReq::Save(records, tx)) {
                    Ok(()) => {
                        rx.await.unwrap_or_else(|_| Err(anyhow::anyhow!("the store's thread has ended")))
                    }
                    Err(_) => Err(anyhow::anyhow!("the store's thread has ended")),
                };
                match saved {
                    Ok(n) => {
                        m.commits.fetch_add(1, Relaxed);
                        m.records_written.fetch_add(n as u64, Relaxed);
                    }
                    Err(e) => {
                        // Nothing acknowledged: the batches stay with the broker; the next
                        // commit retries.
                        m.store_errors.fetch_add(1, Relaxed);
                        return Err((pending, format!("store: {e:#}; retrying at the next flush")));
                    }
                }
            }
            // Committed, outputs at the broker: the batches can go.
            for p in &pending {
                let _ = client.ack(p).await;
            }
            m.unacked.fetch_sub(pending.len() as u64, Relaxed);
            Ok(())
        }))
    }
}

fn percentile(sorted: &[u32], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    f64::from(sorted[i]) / 1000.0
}

/// The health report (the metrics line on stderr, and JSON on [`HEALTH_TOPIC`]).
fn health_json(m: &Metrics, per_s: f64) -> String {
    let mut lags = m.lags_us.lock().map(|mut l| std::mem::take(&mut *l)).unwrap_or_default();
    let mut waits = m.waits_us.lock().map(|mut w| std::mem::take(&mut *w)).unwrap_or_default();
    lags.sort_unstable();
    waits.sort_unstable();
    let p50 = percentile(&lags, 0.5);
    let p99 = percentile(&lags, 0.99);
    let wait_p99 = percentile(&waits, 0.99);
    let f = |x: f64| if x.is_finite() { format!("{x:.1}") } else { "null".into() };
    let heap = crate::heap::heap();
    format!(
        "{{\"vehicles\":{},\"messages_in\":{},\"messages_per_s\":{per_s:.0},\"applied\":{},\"duplicates\":{},\"gaps\":{},\"malformed\":{},\"bad_lines\":{},\"estimates_out\":{},\"events_out\":{},\"lag_p50_ms\":{},\"lag_p99_ms\":{},\"wait_p99_ms\":{},\"restored\":{},\"warm\":{},\"cold\":{},\"evicted\":{},\"commits\":{},\"store_errors\":{},\"unacked\":{},\"reconnects\":{},\"rss_kib\":{},\"heap_in_use_kib\":{},\"heap_free_kib\":{}}}",
        m.vehicles.load(Relaxed),
        m.messages_in.load(Relaxed),
        m.applied.load(Relaxed),
        m.duplicates.load(Relaxed),
        m.gaps.load(Relaxed),
        m.malformed.load(Relaxed),
        m.bad_lines.load(Relaxed),
        m.estimates_out.load(Relaxed),
        m.events_out.load(Relaxed),
        f(p50),
        f(p99),
        f(wait_p99),
        m.restored.load(Relaxed),
        m.warm.load(Relaxed),
        m.cold.load(Relaxed),
        m.evicted.load(Relaxed),
        m.commits.load(Relaxed),
        m.store_errors.load(Relaxed),
        m.unacked.load(Relaxed),
        m.reconnects.load(Relaxed),
        rss_kib(),
        heap.in_use_kib,
        heap.free_kib,
    )
}

fn report(m: &Metrics, what: &str) {
    eprintln!("wsnav-serve: {what} {}", health_json(m, 0.0));
}

async fn health(shared: Arc<Shared>) {
    let period = Duration::from_secs_f64(shared.config.service.health_interval_s);
    let mut tick = tokio::time::interval(period);
    tick.tick().await;
    let mut last = (Instant::now(), 0u64);
    loop {
        tick.tick().await;
        let m = &shared.metrics;
        let n = m.messages_in.load(Relaxed);
        let per_s = (n - last.1) as f64 / last.0.elapsed().as_secs_f64();
        last = (Instant::now(), n);
        let json = health_json(m, per_s);
        eprintln!("wsnav-serve: health {json}");
        let _ = shared.client.try_publish(HEALTH_TOPIC, QoS::AtMostOnce, false, json);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_name_their_vehicle() {
        assert_eq!(vehicle_of("wsnav/car-1/in"), Some("car-1"));
        assert_eq!(vehicle_of("wsnav/car-1/estimate"), None);
        assert_eq!(vehicle_of("wsnav//in"), None);
        assert_eq!(vehicle_of("other/car/in"), None);
        assert_eq!(shard_of("car-1", 4), shard_of("car-1", 4));
    }
}
