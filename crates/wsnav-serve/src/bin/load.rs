//! The load and fault test of scripts/service-test.sh: simulated drives of a fleet published to
//! the service through a real mosquitto on 127.0.0.1, twice:
//!
//! 1. **clean**: the service runs throughout; every estimate is counted (lost, doubled), its lag
//!    from the batch's publication measured, the service's memory read from /proc.
//! 2. **faults**: the same streams; the service is killed with SIGKILL a third of the way in and
//!    started again at once, and the broker restarted (SIGTERM, its database kept) two thirds
//!    of the way in. Every estimate is compared with the clean run's.
//!
//! After each run the service is stopped with SIGTERM and its store read back: every vehicle's
//! snapshot must hold every batch exactly once (its session summary equal, bit for bit, to the
//! in-process reference's). The last line is the summary line; the exit code is 1 when a
//! store misses a batch, an estimate was lost, or the resumed run differs from the clean one.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Parser;
use rumqttc::{AsyncClient, Event, MqttOptions, Packet, QoS};
use wsnav_core::session::Session;
use wsnav_serve::config::ServiceConfig;
use wsnav_serve::payload::{self, EstimateMsg};
use wsnav_serve::store::{SqliteStore, Store};
use wsnav_serve::testkit::{Broker, ServiceProcess, fleet};
use wsnav_serve::vehicle::Template;

#[derive(Parser, Debug)]
struct Args {
    /// Vehicles.
    #[arg(long, default_value_t = 1000)]
    vehicles: usize,
    /// Seconds of drive time.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Replay speed: 1 real time, 0 as fast as the publisher can.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Working directory (brokers' databases, stores, logs).
    #[arg(long)]
    dir: PathBuf,
    /// The mosquitto binary.
    #[arg(long)]
    mosquitto: PathBuf,
    /// The wsnav-serve binary.
    #[arg(long)]
    service: PathBuf,
    /// Skip the faults run.
    #[arg(long)]
    no_faults: bool,
    /// Batch length (ms of drive time): how often each vehicle publishes.
    #[arg(long, default_value_t = 100)]
    batch_ms: u32,
    /// Estimates a second per vehicle (the service's [output] rate_hz).
    #[arg(long, default_value_t = 10.0)]
    estimate_hz: f64,
    /// Publication phases a batch period: the vehicles are dealt out to this many evenly spaced
    /// instants of the period, each publishing its batch at its own.
    #[arg(long, default_value_t = 10)]
    phases: usize,
    /// Distinct simulated drives, shared round-robin by the vehicles (each vehicle still has its
    /// own session, topic and sequence numbers); 0: one for each vehicle.
    #[arg(long, default_value_t = 100)]
    distinct_drives: usize,
}

/// One vehicle's stream and what it must give (shared by the vehicles driving the same drive).
struct Car {
    id: String,
    payloads: Arc<Vec<Vec<u8>>>,
    expected: Arc<Vec<EstimateMsg>>,
    summary: Arc<String>,
}

#[derive(Default)]
struct Received {
    /// Per vehicle: estimate time -> the first copy.
    estimates: Vec<HashMap<i64, EstimateMsg>>,
    /// Copies after the first, and those that differed from the first.
    doubled: u64,
    doubled_differing: u64,
    lags_us: Vec<u32>,
    events: u64,
    total: u64,
}

struct RunResult {
    name: &'static str,
    messages_in: u64,
    received: Received,
    lost: u64,
    rss_base_kib: u64,
    rss_kib: u64,
    store_mismatch: usize,
    wall_s: f64,
}

fn now_unix_ns() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
}

fn main() -> Result<()> {
    let args = Args::parse();
    std::fs::create_dir_all(&args.dir)?;
    let config_path = args.dir.join("service.toml");
    std::fs::write(
        &config_path,
        fleet::config_toml_at(
            "snapshot_interval_s = 1.0\nhealth_interval_s = 5.0\nidle_after_s = 300.0\nshards = 4",
            args.estimate_hz,
        ),
    )?;
    let config = ServiceConfig::load(&config_path)?;
    let template = Template::new(&config)?;

    let t = Instant::now();
    let distinct =
        if args.distinct_drives == 0 { args.vehicles } else { args.distinct_drives.min(args.vehicles) };
    let batch_ns = i64::from(args.batch_ms) * 1_000_000;
    let cars = prepare(&template, args.vehicles, distinct, args.seconds, batch_ns);
    let samples: usize = cars.iter().map(|c| c.payloads.iter().map(Vec::len).sum::<usize>()).sum();
    println!(
        "load: {} vehicles x {} s ({} distinct simulated drives), batches and reference estimates in {:.1} s ({} batches a vehicle, {:.0} bytes a batch)",
        args.vehicles,
        args.seconds,
        distinct,
        t.elapsed().as_secs_f64(),
        cars[0].payloads.len(),
        samples as f64 / (cars.len() * cars[0].payloads.len()) as f64
    );
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let clean = rt.block_on(run(&args, &config_path, &config, &cars, false))?;
    print_run(&clean, &cars);
    let faults = if args.no_faults {
        None
    } else {
        let r = rt.block_on(run(&args, &config_path, &config, &cars, true))?;
        print_run(&r, &cars);
        Some(r)
    };
    let max_vs = |a: &Received, b: &[HashMap<i64, EstimateMsg>]| -> f64 {
        let mut max: f64 = 0.0;
        for (x, y) in a.estimates.iter().zip(b) {
            for (t, e) in x {
                if let Some(f) = y.get(t) {
                    max = max.max(diff_m(e, f));
                }
            }
        }
        max
    };
    let reference: Vec<HashMap<i64, EstimateMsg>> =
        cars.iter().map(|c| c.expected.iter().map(|e| (e.t_ns, *e)).collect()).collect();
    let clean_vs_ref = max_vs(&clean.received, &reference);
    println!("load: clean run against the in-process reference: max difference {clean_vs_ref:e} m");
    let mut lost = clean.lost;
    let mut resumed_m = 0.0_f64;
    let resumed = match &faults {
        Some(f) => {
            lost += f.lost;
            let vs_clean = max_vs(&f.received, &clean.received.estimates);
            resumed_m = vs_clean;
            let vs_ref = max_vs(&f.received, &reference);
            println!(
                "load: faults run against the clean run: max difference {vs_clean:e} m; against the reference {vs_ref:e} m"
            );
            format!("{vs_clean}")
        }
        None => "not run".into(),
    };
    let mut lags = clean.received.lags_us.clone();
    lags.sort_unstable();
    let p99 = percentile_ms(&lags, 0.99);
    let kib = (clean.rss_kib.saturating_sub(clean.rss_base_kib)) as f64 / args.vehicles as f64;
    let estimates: usize = clean.received.estimates.iter().map(HashMap::len).sum();
    let failed = clean.store_mismatch > 0 || faults.as_ref().is_some_and(|f| f.store_mismatch > 0);
    println!(
        "service: {} vehicles, {} messages in, {} estimates out, lost {}, p99 lag {:.0} ms, {:.1} KiB per vehicle, resumed after kill -9: max difference {} m",
        args.vehicles, clean.messages_in, estimates, lost, p99, kib, resumed
    );
    if failed {
        bail!("a store did not hold every batch exactly once");
    }
    // The service's promises, whatever the load: every estimate arrives, and a vehicle resumed
    // after the kill continues bit for bit (a slow machine only makes the lag longer).
    if lost > 0 {
        bail!("{lost} estimates were lost");
    }
    if resumed_m != 0.0 {
        bail!("after the kill -9 the estimates differ from the clean run's by up to {resumed_m} m");
    }
    Ok(())
}

fn diff_m(a: &EstimateMsg, b: &EstimateMsg) -> f64 {
    (a.east_m - b.east_m).hypot(a.north_m - b.north_m)
}

fn percentile_ms(sorted: &[u32], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    f64::from(sorted[((sorted.len() - 1) as f64 * q).round() as usize]) / 1000.0
}

fn print_run(r: &RunResult, cars: &[Car]) {
    let mut lags = r.received.lags_us.clone();
    lags.sort_unstable();
    let expected: usize = cars.iter().map(|c| c.expected.len()).sum();
    let got: usize = r.received.estimates.iter().map(HashMap::len).sum();
    println!(
        "load: {} run in {:.1} s: {} batches published, {} of {} estimates received ({} lost), {} copies more ({} of them differing), {} tyre events; lag p50 {:.1} ms p99 {:.1} ms max {:.1} ms; service RSS {} KiB idle, {} KiB with {} vehicles ({:.1} KiB a vehicle); store: {} vehicles whose snapshot does not hold every batch exactly once",
        r.name,
        r.wall_s,
        r.messages_in,
        got,
        expected,
        r.lost,
        r.received.doubled,
        r.received.doubled_differing,
        r.received.events,
        percentile_ms(&lags, 0.5),
        percentile_ms(&lags, 0.99),
        lags.last().map_or(f64::NAN, |&l| f64::from(l) / 1000.0),
        r.rss_base_kib,
        r.rss_kib,
        cars.len(),
        r.rss_kib.saturating_sub(r.rss_base_kib) as f64 / cars.len() as f64,
        r.store_mismatch,
    );
}

type Prepared = (Arc<Vec<Vec<u8>>>, Arc<Vec<EstimateMsg>>, Arc<String>);

fn prepare(template: &Template, vehicles: usize, distinct: usize, seconds: f64, batch_ns: i64) -> Vec<Car> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let drives: Mutex<Vec<Option<Prepared>>> = Mutex::new((0..distinct).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Relaxed);
                    if i >= distinct {
                        break;
                    }
                    let id = fleet::vehicle_id(i);
                    let payloads = fleet::payloads(&fleet::batches_of(i, seconds, batch_ns));
                    let (expected, v) = fleet::reference(template, &id, &payloads);
                    // Through a snapshot, as the store will give it back (a refusal's reason
                    // is not kept in a snapshot).
                    let mut buf = vec![0; wsnav_core::snapshot::CAPACITY];
                    let n = v.session.snapshot(&mut buf).expect("a snapshot");
                    let restored =
                        Session::restore(&buf[..n], v.session.filter().config()).expect("restored");
                    // (The vehicle id in it left out: the vehicles sharing this drive have their own.)
                    let summary = format!("{:?}", restored.summary()).replace(&format!("{id:?}"), "ID");
                    drives.lock().expect("lock")[i] =
                        Some((Arc::new(payloads), Arc::new(expected), Arc::new(summary)));
                }
            });
        }
    });
    let drives: Vec<Prepared> =
        drives.into_inner().expect("lock").into_iter().map(|d| d.expect("prepared")).collect();
    (0..vehicles)
        .map(|i| {
            let (payloads, expected, summary) = &drives[i % distinct];
            Car {
                id: fleet::vehicle_id(i),
                payloads: Arc::clone(payloads),
                expected: Arc::clone(expected),
                summary: Arc::clone(summary),
            }
        })
        .collect()
}

async fn run(
    args: &Args,
    config_path: &Path,
    config: &ServiceConfig,
    cars: &[Car],
    faults: bool,
) -> Result<RunResult> {
    let name = if faults { "faults" } else { "clean" };
    let dir = args.dir.join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    let broker = Arc::new(Mutex::new(Broker::start(&args.mosquitto, &dir.join("broker"))?));
    let url = broker.lock().expect("lock").url();
    let store = dir.join("state.db");
    let log = dir.join("service.log");
    let service = Arc::new(Mutex::new(Some(ServiceProcess::start(
        &args.service,
        &url,
        &store,
        Some(config_path),
        &log,
    )?)));
    let rss_base_kib = service.lock().expect("lock").as_ref().map_or(0, ServiceProcess::rss_kib);

    // The publisher and the estimates' subscriber: one client, a persistent session.
    let port = broker.lock().expect("lock").port;
    let mut options = MqttOptions::new(format!("wsnav-load-{name}"), "127.0.0.1", port);
    options
        .set_clean_session(false)
        .set_keep_alive(Duration::from_secs(10))
        .set_inflight(2000)
        .set_max_packet_size(1 << 20, 1 << 20);
    let (client, mut eventloop) = AsyncClient::new(options, 2000);
    let index: HashMap<String, usize> = cars.iter().enumerate().map(|(i, c)| (c.id.clone(), i)).collect();
    let received =
        Arc::new(Mutex::new(Received { estimates: vec![HashMap::new(); cars.len()], ..Received::default() }));
    let done = Arc::new(AtomicBool::new(false));
    let connected = Arc::new(tokio::sync::Notify::new());
    let rx_task = {
        let (received, done, connected, client) =
            (Arc::clone(&received), Arc::clone(&done), Arc::clone(&connected), client.clone());
        tokio::spawn(async move {
            // `poll` is never cancelled (a poll dropped half-way can lose a packet): the loop
            // ends on our own DISCONNECT.
            loop {
                let ev = eventloop.poll().await;
                if matches!(ev, Ok(Event::Outgoing(rumqttc::Outgoing::Disconnect)))
                    || done.load(Relaxed) && ev.is_err()
                {
                    break;
                }
                match ev {
                    Ok(Event::Incoming(Packet::ConnAck(_))) => {
                        let c = client.clone();
                        tokio::spawn(async move {
                            let _ = c.subscribe("wsnav/+/estimate", QoS::AtLeastOnce).await;
                            let _ = c.subscribe("wsnav/+/events", QoS::AtLeastOnce).await;
                        });
                    }
                    Ok(Event::Incoming(Packet::SubAck(_))) => connected.notify_one(),
                    Ok(Event::Incoming(Packet::Publish(p))) => {
                        let now = now_unix_ns();
                        let topic = p.topic.clone();
                        let mut parts = topic.split('/');
                        let (_, Some(id), Some(kind)) = (parts.next(), parts.next(), parts.next()) else {
                            continue;
                        };
                        let Some(&i) = index.get(id) else { continue };
                        let mut r = received.lock().expect("lock");
                        r.total += 1;
                        if kind == "events" {
                            r.events += 1;
                            continue;
                        }
                        let Ok(e) = serde_json::from_slice::<EstimateMsg>(&p.payload) else { continue };
                        if let Some(first) = r.estimates[i].get(&e.t_ns) {
                            let differs = format!("{first:?}") != format!("{e:?}");
                            r.doubled += 1;
                            r.doubled_differing += u64::from(differs);
                        } else {
                            if e.sent_ns > 0 {
                                r.lags_us.push(((now - e.sent_ns).max(0) / 1000) as u32);
                            }
                            r.estimates[i].insert(e.t_ns, e);
                        }
                    }
                    Ok(_) => {}
                    Err(_) => tokio::time::sleep(Duration::from_millis(200)).await,
                }
            }
        })
    };
    tokio::time::timeout(Duration::from_secs(10), connected.notified()).await.context("subscribing")?;
    tokio::time::sleep(Duration::from_millis(200)).await;

    let batches = cars[0].payloads.len();
    let start = Instant::now();
    let mut messages_in = 0u64;
    let mut fault_threads = Vec::new();
    // Each vehicle publishes at its own phase of the 100 ms batch period (a fleet's vehicles are
    // not synchronised), in ten slices a period.
    let phases = args.phases.clamp(1, cars.len());
    let per_slice = cars.len().div_ceil(phases);
    for k in 0..batches {
        if faults && k == batches / 3 {
            let (service, url, store, log, bin, cfg) = (
                Arc::clone(&service),
                url.clone(),
                store.clone(),
                log.clone(),
                args.service.clone(),
                config_path.to_path_buf(),
            );
            fault_threads.push(std::thread::spawn(move || -> Result<()> {
                let s = service.lock().expect("lock").take();
                if let Some(s) = s {
                    s.kill9();
                }
                println!("load: faults: service killed (SIGKILL) after {k} batches; restarting it");
                let s = ServiceProcess::start(&bin, &url, &store, Some(&cfg), &log)?;
                *service.lock().expect("lock") = Some(s);
                Ok(())
            }));
        }
        if faults && k == 2 * batches / 3 {
            let broker = Arc::clone(&broker);
            fault_threads.push(std::thread::spawn(move || -> Result<()> {
                println!("load: faults: broker restarted (SIGTERM, database kept) after {k} batches");
                broker.lock().expect("lock").restart()
            }));
        }
        for (slice, chunk) in cars.chunks(per_slice).enumerate() {
            if args.speed > 0.0 {
                let at =
                    (k as f64 + slice as f64 / phases as f64) * f64::from(args.batch_ms) * 1e-3 / args.speed;
                tokio::time::sleep_until((start + Duration::from_secs_f64(at)).into()).await;
            }
            for car in chunk {
                let mut p = car.payloads[k].clone();
                payload::set_sent_ns(&mut p, now_unix_ns());
                client.publish(format!("wsnav/{}/in", car.id), QoS::AtLeastOnce, false, p).await?;
                messages_in += 1;
            }
        }
    }
    let published_s = start.elapsed().as_secs_f64();
    for t in fault_threads {
        t.join().expect("a fault thread")?;
    }
    // Everything in: every expected estimate received, or none more for 20 s (what is
    // missing then is lost), or 5 minutes.
    let expected: usize = cars.iter().map(|c| c.expected.len()).sum();
    let deadline = Instant::now() + Duration::from_secs(300);
    let mut rss_kib = 0;
    let mut last = (0, Instant::now());
    loop {
        let got: usize = received.lock().expect("lock").estimates.iter().map(HashMap::len).sum();
        rss_kib = rss_kib.max(service.lock().expect("lock").as_ref().map_or(0, ServiceProcess::rss_kib));
        if got != last.0 {
            last = (got, Instant::now());
        }
        if got >= expected || Instant::now() > deadline || last.1.elapsed() > Duration::from_secs(20) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let wall_s = start.elapsed().as_secs_f64();
    println!("load: {name}: published in {published_s:.1} s, all in after {wall_s:.1} s");
    // Late copies (redeliveries) have a moment to arrive, then the service stops.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let s = service.lock().expect("lock").take();
    if let Some(s) = s {
        let status = s.terminate()?;
        if !status.success() {
            bail!("the service exited with {status} on SIGTERM; its log: {}", log.display());
        }
    }
    done.store(true, Relaxed);
    let _ = client.disconnect().await;
    let _ = tokio::time::timeout(Duration::from_secs(5), rx_task).await;
    broker.lock().expect("lock").stop();

    // The store: every vehicle's snapshot holds every batch exactly once.
    let mut st = SqliteStore::open(&store)?;
    let mut store_mismatch = 0;
    let template_config = config.run.filter;
    for car in cars {
        let record = st.load(&car.id)?;
        let ok = record.is_some_and(|r| {
            let mut c = template_config;
            c.vehicle.id = wsnav_core::VehicleId::new(&car.id).expect("an id");
            r.last_seq == car.payloads.len() as u64
                && r.snapshot.and_then(|s| Session::restore(&s, &c).ok()).is_some_and(|s| {
                    format!("{:?}", s.summary()).replace(&format!("{:?}", car.id), "ID") == *car.summary
                })
        });
        store_mismatch += usize::from(!ok);
    }
    let received = std::mem::take(&mut *received.lock().expect("lock"));
    let lost = cars
        .iter()
        .zip(&received.estimates)
        .map(|(c, r)| c.expected.iter().filter(|e| !r.contains_key(&e.t_ns)).count() as u64)
        .sum();
    Ok(RunResult { name, messages_in, received, lost, rss_base_kib, rss_kib, store_mismatch, wall_s })
}
