//! The service against a real mosquitto on 127.0.0.1 (skipped, saying so, when mosquitto is not
//! installed): a vehicle's estimates arrive, equal to the in-process reference; a malformed
//! payload is counted and dropped without stopping any vehicle; a restart restores each vehicle
//! from the store and skips the batches its snapshot already holds, after SIGTERM and after
//! SIGKILL alike.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rumqttc::{Client, Event, MqttOptions, Packet, QoS};
use wsnav_serve::config::ServiceConfig;
use wsnav_serve::payload::{self, EstimateMsg};
use wsnav_serve::testkit::{Broker, ServiceProcess, find_mosquitto, fleet};
use wsnav_serve::vehicle::Template;

const SERVICE: &str = env!("CARGO_BIN_EXE_wsnav-serve");

struct Setup {
    dir: PathBuf,
    broker: Broker,
    config: PathBuf,
    template: Template,
}

impl Drop for Setup {
    fn drop(&mut self) {
        self.broker.stop();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn setup(name: &str) -> Option<Setup> {
    setup_with(name, "")
}

fn setup_with(name: &str, extra: &str) -> Option<Setup> {
    let Some(bin) = find_mosquitto() else {
        eprintln!("skipped: mosquitto is not installed (apt-get install mosquitto)");
        return None;
    };
    let dir = std::env::temp_dir().join(format!("wsnav-serve-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let broker = Broker::start(&bin, &dir.join("broker")).unwrap();
    let config = dir.join("service.toml");
    std::fs::write(
        &config,
        fleet::config_toml(&format!(
            "snapshot_interval_s = 0.3\nhealth_interval_s = 0.3\nshards = 2\n{extra}"
        )),
    )
    .unwrap();
    let template = Template::new(&ServiceConfig::load(&config).unwrap()).unwrap();
    Some(Setup { dir, broker, config, template })
}

impl Setup {
    fn service(&self) -> ServiceProcess {
        ServiceProcess::start(
            Path::new(SERVICE),
            &self.broker.url(),
            &self.dir.join("state.db"),
            Some(&self.config),
            &self.dir.join("service.log"),
        )
        .unwrap()
    }

    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("service.log")).unwrap_or_default()
    }
}

#[derive(Default)]
struct Got {
    estimates: HashMap<String, Vec<EstimateMsg>>,
    health: Option<serde_json::Value>,
}

/// A vehicle's side: publishes batches, collects the estimates and the health reports.
struct Peer {
    client: Client,
    got: Arc<Mutex<Got>>,
}

impl Peer {
    fn connect(port: u16, id: &str) -> Self {
        let mut options = MqttOptions::new(id, "127.0.0.1", port);
        options.set_max_packet_size(1 << 20, 1 << 20).set_inflight(500);
        let (client, mut connection) = Client::new(options, 1000);
        client.subscribe("wsnav/+/estimate", QoS::AtLeastOnce).unwrap();
        client.subscribe("wsnav/health", QoS::AtMostOnce).unwrap();
        let got = Arc::new(Mutex::new(Got::default()));
        let (tx, rx) = std::sync::mpsc::channel();
        let sink = Arc::clone(&got);
        std::thread::spawn(move || {
            let mut subacks = 0;
            for ev in connection.iter() {
                match ev {
                    Ok(Event::Incoming(Packet::SubAck(_))) => {
                        subacks += 1;
                        if subacks == 2 {
                            let _ = tx.send(());
                        }
                    }
                    Ok(Event::Incoming(Packet::Publish(p))) => {
                        let topic = p.topic.clone();
                        let mut g = sink.lock().unwrap();
                        if topic == "wsnav/health" {
                            g.health = serde_json::from_slice(&p.payload).ok();
                        } else if let Some(v) =
                            topic.strip_prefix("wsnav/").and_then(|t| t.strip_suffix("/estimate"))
                        {
                            let e: EstimateMsg = serde_json::from_slice(&p.payload).unwrap();
                            g.estimates.entry(v.to_owned()).or_default().push(e);
                        }
                    }
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
        });
        rx.recv_timeout(Duration::from_secs(10)).expect("subscribed");
        Self { client, got }
    }

    fn publish(&self, vehicle: &str, payload: Vec<u8>) {
        self.client.publish(format!("wsnav/{vehicle}/in"), QoS::AtLeastOnce, false, payload).unwrap();
    }

    fn wait(&self, what: &str, secs: u64, done: impl Fn(&Got) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(secs);
        while Instant::now() < deadline {
            if done(&self.got.lock().unwrap()) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("timed out waiting for {what}");
    }

    fn estimates(&self, vehicle: &str) -> Vec<EstimateMsg> {
        self.got.lock().unwrap().estimates.get(vehicle).cloned().unwrap_or_default()
    }

    fn health(&self, key: &str) -> u64 {
        self.got.lock().unwrap().health.as_ref().and_then(|h| h[key].as_u64()).unwrap_or(0)
    }
}

/// `got` is `expected`, or the first difference is shown.
#[track_caller]
fn assert_same(got: &[EstimateMsg], expected: &[EstimateMsg], what: &str) {
    if let Some(i) = (0..got.len().max(expected.len())).find(|&i| got.get(i) != expected.get(i)) {
        panic!(
            "{what}: {} estimates, {} expected; the first difference at {i}:\n got      {:?}\n expected {:?}",
            got.len(),
            expected.len(),
            got.get(i),
            expected.get(i)
        );
    }
}

fn drive(i: usize, seconds: f64) -> Vec<Vec<u8>> {
    fleet::payloads(&fleet::batches(i, seconds))
}

#[test]
fn a_vehicles_estimates_arrive() {
    let Some(s) = setup("arrive") else { return };
    let service = s.service();
    let peer = Peer::connect(s.broker.port, "t-arrive");
    let payloads = drive(1, 8.0);
    let (expected, _) = fleet::reference(&s.template, "car-1", &payloads);
    assert!(expected.len() > 50, "the drive gives estimates");
    for p in &payloads {
        peer.publish("car-1", p.clone());
    }
    peer.wait("the estimates", 30, |g| g.estimates.get("car-1").is_some_and(|e| e.len() >= expected.len()));
    assert_same(
        &peer.estimates("car-1"),
        &expected,
        "the service's estimates are the reference's, bit for bit",
    );
    assert!(service.terminate().unwrap().success(), "exit 0 on SIGTERM; log:\n{}", s.log());
}

#[test]
fn a_malformed_payload_does_not_stop_other_vehicles() {
    let Some(s) = setup("malformed") else { return };
    let _service = s.service();
    let peer = Peer::connect(s.broker.port, "t-malformed");
    let (a, b) = (drive(2, 5.0), drive(3, 5.0));
    let (ea, _) = fleet::reference(&s.template, "car-2", &a);
    let (eb, _) = fleet::reference(&s.template, "car-3", &b);
    for (k, (pa, pb)) in a.iter().zip(&b).enumerate() {
        if k == 10 {
            peer.publish("car-2", b"not a batch".to_vec());
            let mut truncated = pa.clone();
            truncated.truncate(pa.len() - 3);
            peer.publish("car-3", truncated);
            peer.publish("car-3", payload::encode_text(1, 10_000, 0, 0, "(1.0) can0 123#00"));
        }
        peer.publish("car-2", pa.clone());
        peer.publish("car-3", pb.clone());
    }
    peer.wait("both vehicles' estimates", 30, |g| {
        g.estimates.get("car-2").is_some_and(|e| e.len() >= ea.len())
            && g.estimates.get("car-3").is_some_and(|e| e.len() >= eb.len())
    });
    assert_same(&peer.estimates("car-2"), &ea, "car-2");
    assert_same(&peer.estimates("car-3"), &eb, "car-3");
    peer.wait("the health report", 10, |g| {
        g.health.as_ref().is_some_and(|h| h["malformed"].as_u64() == Some(3))
    });
    let log = s.log();
    assert!(log.contains("vehicle car-2: malformed payload (11 bytes) dropped: not a wsnav batch"), "{log}");
    assert!(log.contains("vehicle car-3: malformed payload"), "{log}");
    assert!(
        log.contains(
            "vehicle car-3: batch 10000 dropped: candump lines, but the service has no [can] mapping"
        ),
        "{log}"
    );
}

#[test]
fn a_restart_restores_from_the_store_and_skips_applied_batches() {
    let Some(s) = setup("restart") else { return };
    let payloads = drive(4, 10.0);
    let (expected, _) = fleet::reference(&s.template, "car-4", &payloads);
    let seqs_below = |n: u64| expected.iter().filter(|e| e.seq <= n).count();
    let peer = Peer::connect(s.broker.port, "t-restart");

    // A graceful restart: SIGTERM snapshots and acknowledges everything.
    let service = s.service();
    for p in &payloads[..40] {
        peer.publish("car-4", p.clone());
    }
    peer.wait("the first 40 batches' estimates", 30, |g| {
        g.estimates.get("car-4").is_some_and(|e| e.len() >= seqs_below(40))
    });
    assert!(service.terminate().unwrap().success());
    let service = s.service();
    // Every batch again from the first: the first 40 are in the snapshot and must be skipped.
    for p in &payloads[..70] {
        peer.publish("car-4", p.clone());
    }
    peer.wait("up to batch 70", 30, |g| g.estimates.get("car-4").is_some_and(|e| e.len() >= seqs_below(70)));
    std::thread::sleep(Duration::from_millis(300));
    assert_same(&peer.estimates("car-4"), &expected[..seqs_below(70)], "no estimate twice, none missing");
    peer.wait("the health report", 10, |g| {
        g.health.as_ref().is_some_and(|h| h["duplicates"].as_u64() == Some(40))
    });
    assert_eq!(peer.health("restored"), 1, "the vehicle came from its snapshot");

    // A crash: SIGKILL right after batch 85's estimates, before or after a commit; the broker
    // redelivers what was not acknowledged, the restored vehicle skips what its snapshot holds
    // and continues.
    for p in &payloads[70..85] {
        peer.publish("car-4", p.clone());
    }
    peer.wait("up to batch 85", 30, |g| g.estimates.get("car-4").is_some_and(|e| e.len() >= seqs_below(85)));
    service.kill9();
    let _service = s.service();
    for p in &payloads[85..] {
        peer.publish("car-4", p.clone());
    }
    let distinct =
        |e: &[EstimateMsg]| e.iter().map(|x| x.t_ns).collect::<std::collections::HashSet<_>>().len();
    peer.wait("every estimate", 30, |g| {
        g.estimates.get("car-4").is_some_and(|e| distinct(e) >= expected.len())
    });
    // The estimates between the last commit and the kill come twice, identical.
    let mut first: HashMap<i64, EstimateMsg> = HashMap::new();
    let mut got = Vec::new();
    for e in peer.estimates("car-4") {
        if let Some(f) = first.get(&e.t_ns) {
            assert_eq!(*f, e, "a copy published again after the kill is identical");
        } else {
            first.insert(e.t_ns, e);
            got.push(e);
        }
    }
    assert_same(&got, &expected, "after kill -9 the drive continues exactly");
}

#[test]
fn an_idle_vehicle_is_dropped_and_restored_from_the_store() {
    let Some(s) = setup_with("idle", "idle_after_s = 0.5") else { return };
    let _service = s.service();
    let peer = Peer::connect(s.broker.port, "t-idle");
    let payloads = drive(5, 6.0);
    let (expected, _) = fleet::reference(&s.template, "car-5", &payloads);
    let seqs_below = |n: u64| expected.iter().filter(|e| e.seq <= n).count();
    for p in &payloads[..30] {
        peer.publish("car-5", p.clone());
    }
    peer.wait("the first 30 batches' estimates", 30, |g| {
        g.estimates.get("car-5").is_some_and(|e| e.len() >= seqs_below(30))
    });
    peer.wait("the vehicle dropped", 10, |g| {
        g.health
            .as_ref()
            .is_some_and(|h| h["evicted"].as_u64() == Some(1) && h["vehicles"].as_u64() == Some(0))
    });
    for p in &payloads[30..] {
        peer.publish("car-5", p.clone());
    }
    peer.wait("every estimate", 30, |g| g.estimates.get("car-5").is_some_and(|e| e.len() >= expected.len()));
    assert_same(&peer.estimates("car-5"), &expected, "a vehicle dropped from memory continues exactly");
    peer.wait("the health report", 10, |g| {
        g.health.as_ref().is_some_and(|h| h["restored"].as_u64() == Some(1))
    });
}
