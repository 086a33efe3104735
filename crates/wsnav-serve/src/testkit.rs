//! For the tests and the load generator: a mosquitto broker on a free 127.0.0.1 port (its own
//! configuration and persistence directory) and the service as a child process. Nothing here
//! listens anywhere but 127.0.0.1.

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// The mosquitto binary: `$WSNAV_MOSQUITTO` (when set, that file or none), else `mosquitto` on
/// the PATH, else /usr/sbin/mosquitto (Debian's package puts it there, outside a user's PATH).
pub fn find_mosquitto() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("WSNAV_MOSQUITTO") {
        return Some(PathBuf::from(p)).filter(|p| p.is_file());
    }
    let on_path = std::env::var_os("PATH")
        .and_then(|paths| std::env::split_paths(&paths).map(|d| d.join("mosquitto")).find(|p| p.is_file()));
    on_path.or_else(|| Some(PathBuf::from("/usr/sbin/mosquitto")).filter(|p| p.is_file()))
}

/// A free TCP port on 127.0.0.1 (bound and released: good enough for a test).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(l.local_addr()?.port())
}

fn wait_for_port(port: u16, timeout: Duration) -> Result<()> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bail!("nothing listens on 127.0.0.1:{port} after {timeout:?}")
}

fn signal(pid: u32, sig: &str) {
    let _ = Command::new("kill").arg(format!("-{sig}")).arg(pid.to_string()).status();
}

/// A mosquitto broker on 127.0.0.1, persistent (its database in its directory, so that a
/// restart keeps the sessions and the messages queued for them).
#[derive(Debug)]
pub struct Broker {
    /// Its port.
    pub port: u16,
    dir: PathBuf,
    bin: PathBuf,
    child: Option<Child>,
}

impl Broker {
    /// Starts mosquitto `bin` in `dir` on a free port.
    pub fn start(bin: &Path, dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir)?;
        let port = free_port()?;
        let mut b = Self { port, dir: dir.to_path_buf(), bin: bin.to_path_buf(), child: None };
        b.spawn()?;
        Ok(b)
    }

    /// `mqtt://127.0.0.1:PORT`.
    pub fn url(&self) -> String {
        format!("mqtt://127.0.0.1:{}", self.port)
    }

    fn spawn(&mut self) -> Result<()> {
        let conf = self.dir.join("mosquitto.conf");
        // Inflight and queue limits raised: the service holds its acknowledgements until its
        // snapshot is committed (up to snapshot_interval_s of traffic), and the queue must hold
        // what arrives while the service is down.
        let text = format!(
            "listener {port} 127.0.0.1\nallow_anonymous true\npersistence true\npersistence_location {dir}/\n\
             max_inflight_messages 60000\nmax_queued_messages 10000000\nmax_queued_bytes 0\n\
             set_tcp_nodelay true\nuser root\nlog_dest file {dir}/mosquitto.log\nlog_type error\nlog_type warning\n",
            port = self.port,
            dir = self.dir.display()
        );
        std::fs::write(&conf, text)?;
        let child = Command::new(&self.bin)
            .arg("-c")
            .arg(&conf)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {}", self.bin.display()))?;
        self.child = Some(child);
        wait_for_port(self.port, Duration::from_secs(10))
    }

    /// Stops it (SIGTERM: it writes its database) and starts it again on the same port.
    pub fn restart(&mut self) -> Result<()> {
        self.stop();
        self.spawn()
    }

    /// Stops it (SIGTERM) and waits.
    pub fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            signal(c.id(), "TERM");
            let _ = c.wait();
        }
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The service as a child process, its stderr in a log file.
#[derive(Debug)]
pub struct ServiceProcess {
    child: Child,
    /// Its log.
    pub log: PathBuf,
}

impl ServiceProcess {
    /// Starts `bin --broker URL --store STORE [--config CONFIG]`, its stderr appended to `log`.
    pub fn start(bin: &Path, broker: &str, store: &Path, config: Option<&Path>, log: &Path) -> Result<Self> {
        let out = std::fs::OpenOptions::new().create(true).append(true).open(log)?;
        let mut cmd = Command::new(bin);
        cmd.arg("--broker").arg(broker).arg("--store").arg(store);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(out)
            .spawn()
            .with_context(|| format!("starting {}", bin.display()))?;
        let s = Self { child, log: log.to_path_buf() };
        // Connected (and subscribed) when the log says so.
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut seen = false;
        while Instant::now() < deadline {
            let text = std::fs::read_to_string(log).unwrap_or_default();
            if text.matches("connected (session present").count() > 0 {
                seen = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        if !seen {
            bail!("the service did not connect within 20 s; its log:\n{}", std::fs::read_to_string(log)?);
        }
        // The subscription is a round trip after the connection.
        std::thread::sleep(Duration::from_millis(200));
        Ok(s)
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its resident memory (KiB), from /proc.
    pub fn rss_kib(&self) -> u64 {
        std::fs::read_to_string(format!("/proc/{}/status", self.pid()))
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("VmRSS:"))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            })
            .unwrap_or(0)
    }

    /// SIGKILL: a crash.
    pub fn kill9(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM, and waits for it to exit; its exit status.
    pub fn terminate(mut self) -> Result<std::process::ExitStatus> {
        signal(self.child.id(), "TERM");
        Ok(self.child.wait()?)
    }
}

impl Drop for ServiceProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The simulated fleet: every vehicle the same car (the paper's garage loop: 1.6 m track,
/// 100 ticks a revolution) driving with its own noise (its seed), at 100 Hz wheels, 50 Hz gyro
/// and 10 Hz GNSS.
pub mod fleet {
    use wsnav_core::measurement::{Measurement, Stamped};
    use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator};

    use crate::payload::{self, EstimateMsg};
    use crate::vehicle::{Out, Template, Vehicle};

    /// Batches are this long (ns of drive time) unless said otherwise.
    pub const BATCH_NS: i64 = 100_000_000;

    /// The vehicle id of fleet member `i`.
    pub fn vehicle_id(i: usize) -> String {
        format!("car-{i:05}")
    }

    fn sim(seed: u64, seconds: f64) -> SimConfig {
        let mut c = SimConfig::new(Scenario::Garage, seed);
        c.duration_s = seconds;
        c.wheel_rate_hz = 100.0;
        c.gyro_rate_hz = 50.0;
        c.gnss_rate_hz = 10.0;
        c.truth_rate_hz = 1.0;
        c
    }

    /// The service configuration for this car: `[service]` with `service`'s lines, the car's
    /// geometry, 10 estimates a second.
    pub fn config_toml(service: &str) -> String {
        config_toml_at(service, 10.0)
    }

    /// [`config_toml`] with `rate_hz` estimates a second.
    pub fn config_toml_at(service: &str, rate_hz: f64) -> String {
        let c = sim(0, 10.0);
        format!(
            "[service]\n{service}\n[vehicle]\ntrack_m = {}\nwheel_radius_m = 0.31\nantenna_m = [{}, {}]\n\
             [input]\nticks_per_rev = {}\n[output]\nrate_hz = {rate_hz:?}\n",
            c.vehicle.track_m, c.vehicle.antenna_m[0], c.vehicle.antenna_m[1], c.ticks_per_rev
        )
    }

    /// Vehicle `i`'s drive of `seconds`, cut into batches of [`BATCH_NS`].
    ///
    /// # Panics
    /// When `seconds` is not a valid drive length.
    pub fn batches(i: usize, seconds: f64) -> Vec<Vec<Stamped<Measurement>>> {
        batches_of(i, seconds, BATCH_NS)
    }

    /// [`batches`] of `batch_ns`.
    ///
    /// # Panics
    /// When `seconds` is not a valid drive length.
    pub fn batches_of(i: usize, seconds: f64, batch_ns: i64) -> Vec<Vec<Stamped<Measurement>>> {
        let sim = Simulator::new(sim(1000 + i as u64, seconds)).expect("a valid drive");
        let mut out: Vec<Vec<Stamped<Measurement>>> = Vec::new();
        let mut start = None;
        for e in sim {
            let SimEvent::Measurement(m) = e else { continue };
            let t0 = *start.get_or_insert(m.stamp_ns);
            let k = ((m.stamp_ns - t0) / batch_ns) as usize;
            while out.len() <= k {
                out.push(Vec::new());
            }
            out[k].push(m);
        }
        out
    }

    /// The batches as payloads (sequence numbers from 1, drive 0, `sent_ns` 0: set it on
    /// sending with [`payload::set_sent_ns`]).
    pub fn payloads(batches: &[Vec<Stamped<Measurement>>]) -> Vec<Vec<u8>> {
        batches.iter().enumerate().map(|(k, b)| payload::encode_samples(k as u64 + 1, 0, 0, b)).collect()
    }

    /// The uninterrupted reference: the payloads applied in order to a fresh vehicle, through the
    /// service's own code, and every estimate it gives.
    ///
    /// # Panics
    /// On a payload that is not a valid batch, or an invalid vehicle id.
    pub fn reference(template: &Template, id: &str, payloads: &[Vec<u8>]) -> (Vec<EstimateMsg>, Vehicle) {
        let (mut v, _) = template.open(id, None, 0).expect("a vehicle");
        let mut outs = Vec::new();
        for p in payloads {
            let batch = payload::decode(p).expect("a valid batch");
            v.apply(&batch, template, &mut outs).expect("applied");
        }
        let estimates = outs
            .into_iter()
            .filter_map(|o| match o {
                Out::Estimate(e) => Some(e),
                Out::Event(_) => None,
            })
            .collect();
        (estimates, v)
    }
}
