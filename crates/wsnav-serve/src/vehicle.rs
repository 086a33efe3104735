//! One vehicle's session and its place in the stream: opened from its stored record (restored
//! from the snapshot, warm from the calibration, or cold), batches applied once each in
//! sequence order, and the record written back. Sans IO: the service and the load generator's
//! reference run share it, so both push exactly the same measurements.

use std::sync::Arc;

use anyhow::{Context, Result};
use wsnav_core::calibration::Calibration;
use wsnav_core::filter::Config;
use wsnav_core::measurement::{Measurement, Stamped};
use wsnav_core::session::{FilterKind, Session, SessionOptions, Step};
use wsnav_core::tyre::{TyreConfig, TyreEvent};
use wsnav_core::{VehicleId, snapshot};
use wsnav_io::can::CanDecoder;
use wsnav_io::nmea::NmeaOptions;

use crate::config::ServiceConfig;
use crate::payload::{Batch, Body, EstimateMsg, Malformed};
use crate::store::VehicleRecord;

/// What every vehicle's session is made from.
#[derive(Clone, Debug)]
pub struct Template {
    config: Config,
    kind: FilterKind,
    options: SessionOptions,
    tyre_monitor: bool,
    can: Option<CanDecoder>,
    can_bus: Option<String>,
    nmea: NmeaOptions,
}

impl Template {
    /// The template of a service configuration (reads the DBC of `[can]`, if any).
    pub fn new(config: &ServiceConfig) -> Result<Self> {
        let can = match &config.run.topics.can {
            Some(c) => Some(CanDecoder::new(c).map_err(|e| anyhow::anyhow!("{e}"))?),
            None => None,
        };
        Ok(Self {
            config: config.run.filter,
            kind: config.kind,
            options: SessionOptions {
                output_period_ns: config.run.output_period_ns(),
                ..SessionOptions::default()
            },
            tyre_monitor: config.service.tyre_monitor,
            can,
            can_bus: config.run.topics.can.as_ref().and_then(|c| c.bus.clone()),
            nmea: NmeaOptions { hdop_sigma_m: config.run.filter.tuning.gnss_position_sigma_m },
        })
    }

    /// The filter configuration of vehicle `id`.
    pub fn config_for(&self, id: &str) -> Result<Config> {
        let mut c = self.config;
        c.vehicle.id = VehicleId::new(id).map_err(|e| anyhow::anyhow!("vehicle id '{id}': {e}"))?;
        Ok(c)
    }

    fn session(&self, config: &Config, calibration: Option<Calibration>) -> Result<Session> {
        let options = SessionOptions { warm_start: calibration, ..self.options };
        let mut s = Session::new(self.kind, *config, options).map_err(|e| anyhow::anyhow!("{e}"))?;
        if self.tyre_monitor {
            s.enable_tyre_monitor(TyreConfig::default());
        }
        Ok(s)
    }

    /// Opens vehicle `id` for a batch of drive `drive`, from its stored record: the snapshot when
    /// it is of this drive (the drive goes on where it was), else a new session warm from the
    /// stored calibration, else cold.
    pub fn open(&self, id: &str, record: Option<VehicleRecord>, drive: u32) -> Result<(Vehicle, Opened)> {
        let config = self.config_for(id)?;
        let record = record.unwrap_or_default();
        let calibration = record.calibration.as_deref().and_then(|b| Calibration::from_bytes(b).ok());
        let mut opened = if calibration.is_some() { Opened::Warm } else { Opened::Cold };
        let mut session = None;
        if let Some(snap) = record.snapshot.as_deref().filter(|_| record.drive == drive) {
            match Session::restore(snap, &config) {
                Ok(s) => {
                    session = Some(s);
                    opened = Opened::Restored;
                }
                Err(e) => opened = Opened::RefusedSnapshot(e.to_string()),
            }
        }
        let session = match session {
            Some(s) => s,
            None => self.session(&config, calibration).with_context(|| format!("vehicle {id}"))?,
        };
        let vehicle = Vehicle {
            id: id.to_owned(),
            session,
            drive,
            last_seq: record.last_seq,
            can: self.can.clone(),
            dirty: false,
        };
        Ok((vehicle, opened))
    }
}

impl Template {
    /// Vehicle `id` unpacked ([`Vehicle::pack`]): its session restored from the snapshot; and
    /// the buffer the snapshot was held in, for [`Vehicle::pack`] to reuse.
    pub fn unpack(&self, id: &str, p: Packed, bufs: &mut PackBuffers) -> Result<(Vehicle, Arc<Vec<u8>>)> {
        let config = self.config_for(id)?;
        let bytes = &mut bufs.snapshot[..p.len.min(snapshot::CAPACITY)];
        if !decompress(&p.snapshot, p.len, bytes) {
            anyhow::bail!("vehicle {id}: its packed snapshot does not decompress");
        }
        let session =
            Session::restore(bytes, &config).map_err(|e| anyhow::anyhow!("vehicle {id}: restore: {e}"))?;
        let vehicle = Vehicle {
            id: id.to_owned(),
            session,
            drive: p.drive,
            last_seq: p.last_seq,
            can: p.can.map(|c| *c),
            dirty: p.dirty,
        };
        Ok((vehicle, p.snapshot))
    }
}

/// How a vehicle was opened.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Opened {
    /// From its snapshot: the drive continues.
    Restored,
    /// A new session from its stored calibration.
    Warm,
    /// A new session from the nominal values.
    Cold,
    /// Its snapshot was refused (the configuration changed, say); a new session, warm if it had
    /// a calibration.
    RefusedSnapshot(String),
}

/// What a batch gave.
#[derive(Clone, Debug, PartialEq)]
pub enum Out {
    /// An estimate.
    Estimate(EstimateMsg),
    /// A tyre event.
    Event(TyreEvent),
}

/// What became of a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Applied {
    /// Applied: its measurements pushed (`bad_lines` text lines that did not decode).
    Applied {
        /// Measurements pushed.
        measurements: usize,
        /// Text lines that gave nothing (bad lines, unmapped frames are not counted).
        bad_lines: usize,
    },
    /// Its sequence number is not above the last applied: already in the session, skipped.
    Duplicate,
}

/// A vehicle in memory.
#[derive(Debug)]
pub struct Vehicle {
    /// Its id.
    pub id: String,
    /// Its session.
    pub session: Session,
    /// The drive the session belongs to.
    pub drive: u32,
    /// The last batch applied.
    pub last_seq: u64,
    can: Option<CanDecoder>,
    /// Changed since its record was last written.
    pub dirty: bool,
}

impl Vehicle {
    /// Applies `batch` (once: a batch at or below the last sequence number is a
    /// [`Applied::Duplicate`]), its estimates and tyre events appended to `out`.
    pub fn apply(
        &mut self,
        batch: &Batch,
        template: &Template,
        out: &mut Vec<Out>,
    ) -> Result<Applied, Malformed> {
        if batch.seq <= self.last_seq {
            return Ok(Applied::Duplicate);
        }
        let mut bad_lines = 0;
        let decoded;
        let measurements: &[Stamped<Measurement>] = match &batch.body {
            Body::Samples(s) => s,
            Body::Candump(text) => {
                let Some(can) = self.can.as_mut() else {
                    return Err(Malformed("candump lines, but the service has no [can] mapping".into()));
                };
                let mut ms = Vec::new();
                for line in text.lines() {
                    match wsnav_io::candump::parse_line(line) {
                        Ok(Some(f))
                            if !f.remote && template.can_bus.as_deref().is_none_or(|b| b == f.interface) =>
                        {
                            match can.decode(f.id, &f.data) {
                                Ok(found) => {
                                    ms.extend(
                                        found
                                            .into_iter()
                                            .flatten()
                                            .map(|value| Stamped { stamp_ns: f.stamp_ns, value }),
                                    );
                                }
                                Err(_) => bad_lines += 1,
                            }
                        }
                        Ok(_) => {}
                        Err(_) => bad_lines += 1,
                    }
                }
                if ms.is_empty() && bad_lines > 0 {
                    return Err(Malformed(format!("none of the candump lines decodes ({bad_lines} bad)")));
                }
                decoded = ms;
                &decoded
            }
            Body::Nmea(text) => {
                let rec = wsnav_io::nmea::read_text(text, "nmea", &template.nmea)
                    .map_err(|e| Malformed(format!("NMEA: {e}")))?;
                bad_lines = rec.skipped.len();
                decoded = rec.items.into_iter().map(|i| i.measurement).collect();
                &decoded
            }
        };
        if batch.drive != self.drive {
            // A new drive: a new session, warm from what the last one learnt.
            let calibration = self.session.filter().calibration();
            let config = *self.session.filter().config();
            self.session = template.session(&config, calibration).map_err(|e| Malformed(e.to_string()))?;
            self.drive = batch.drive;
        }
        // The step is the batch's alone (a vehicle does not carry its ~700 bytes between batches).
        let mut step = Step::default();
        for m in measurements {
            self.session.push_into(m, &mut step);
            if let Some(o) = &step.output {
                out.push(Out::Estimate(EstimateMsg::of(o, batch.seq, batch.sent_ns)));
            }
            out.extend(step.tyre_events.iter().map(|e| Out::Event(*e)));
        }
        self.last_seq = batch.seq;
        self.dirty = true;
        Ok(Applied::Applied { measurements: measurements.len(), bad_lines })
    }

    /// The record to store: the snapshot, the calibration, the place in the stream. (The session
    /// settled first: a snapshot a second would otherwise redo the check's newest deferred refit
    /// every time.)
    pub fn record(&mut self, buf: &mut [u8; snapshot::CAPACITY]) -> Result<VehicleRecord> {
        self.session.settle();
        let n =
            self.session.snapshot(buf).map_err(|e| anyhow::anyhow!("vehicle {}: snapshot: {e}", self.id))?;
        Ok(VehicleRecord {
            drive: self.drive,
            last_seq: self.last_seq,
            snapshot: Some(buf[..n].to_vec()),
            calibration: self.session.filter().calibration().map(|c| c.to_bytes().to_vec()),
        })
    }

    /// The vehicle packed: its session settled, snapshotted and compressed (LZ4), ~8 KiB instead
    /// of the session's ~18 KiB; [`Template::unpack`] gives it back, continuing bit for bit.
    /// `reuse`: the buffer its last packing was held in, written over when no commit holds it
    /// still (a vehicle's long-lived block stays where it is: less fragmentation). The vehicle
    /// is given back when its session cannot be snapshotted.
    pub fn pack(
        mut self,
        bufs: &mut PackBuffers,
        reuse: Option<Arc<Vec<u8>>>,
    ) -> Result<Packed, (Box<Self>, String)> {
        self.session.settle();
        let packed = match self.session.snapshot(&mut bufs.snapshot[..]) {
            Ok(n) => lz4_flex::block::compress_into(&bufs.snapshot[..n], &mut bufs.compressed)
                .map(|m| (n, m))
                .map_err(|e| e.to_string()),
            Err(e) => Err(e.to_string()),
        };
        let (n, m) = match packed {
            Ok(nm) => nm,
            Err(e) => {
                let why = format!("vehicle {}: snapshot: {e}", self.id);
                return Err((Box::new(self), why));
            }
        };
        let compressed = &bufs.compressed[..m];
        let mut held = reuse.unwrap_or_default();
        if let Some(v) = Arc::get_mut(&mut held).filter(|v| v.capacity() >= m) {
            v.clear();
            v.extend_from_slice(compressed);
        } else {
            // Room to grow by a little (a drive's snapshots grow slowly): 512-byte steps.
            let mut v = Vec::with_capacity(m.next_multiple_of(512));
            v.extend_from_slice(compressed);
            held = Arc::new(v);
        }
        Ok(Packed {
            drive: self.drive,
            last_seq: self.last_seq,
            len: n,
            snapshot: held,
            calibration: self.session.filter().calibration().map(|c| c.to_bytes().into()),
            can: self.can.map(Box::new),
            dirty: self.dirty,
        })
    }
}

/// Decompresses a packed snapshot of `len` bytes into `out`: true when exactly `len` came out.
fn decompress(compressed: &[u8], len: usize, out: &mut [u8]) -> bool {
    lz4_flex::block::decompress_into(compressed, out).is_ok_and(|n| n == len)
}

/// The buffers a shard packs and unpacks its vehicles with.
#[derive(Debug)]
pub struct PackBuffers {
    /// A snapshot.
    pub snapshot: Box<[u8; snapshot::CAPACITY]>,
    compressed: Box<[u8]>,
}

impl Default for PackBuffers {
    fn default() -> Self {
        Self {
            snapshot: Box::new([0; snapshot::CAPACITY]),
            compressed: vec![0; lz4_flex::block::get_maximum_output_size(snapshot::CAPACITY)].into(),
        }
    }
}

/// A vehicle between its batches ([`Vehicle::pack`]): its session as a compressed snapshot.
#[derive(Clone, Debug)]
pub struct Packed {
    /// The drive the session belongs to.
    pub drive: u32,
    /// The last batch applied.
    pub last_seq: u64,
    /// The snapshot's length.
    len: usize,
    /// The session's snapshot, LZ4-compressed; shared with a store write under way.
    snapshot: Arc<Vec<u8>>,
    calibration: Option<Box<[u8]>>,
    can: Option<Box<CanDecoder>>,
    /// Changed since its record was last written.
    pub dirty: bool,
}

impl Packed {
    /// What [`Packed::record`] makes the stored record of (shared, not copied).
    pub fn stored(&self) -> StoredPacked {
        StoredPacked {
            drive: self.drive,
            last_seq: self.last_seq,
            len: self.len,
            snapshot: Arc::clone(&self.snapshot),
            calibration: self.calibration.as_deref().map(<[u8]>::to_vec),
        }
    }

    /// Bytes held (the compressed snapshot and the calibration).
    pub fn held_bytes(&self) -> usize {
        self.snapshot.len() + self.calibration.as_ref().map_or(0, |c| c.len())
    }
}

/// A packed vehicle's record before it is decompressed (by the store's thread, one at a time).
#[derive(Clone, Debug)]
pub struct StoredPacked {
    drive: u32,
    last_seq: u64,
    len: usize,
    snapshot: Arc<Vec<u8>>,
    calibration: Option<Vec<u8>>,
}

impl StoredPacked {
    /// The record to store (the snapshot decompressed: the store holds
    /// [`Session::snapshot`]'s bytes).
    pub fn record(self) -> Result<VehicleRecord> {
        let mut snapshot = vec![0; self.len];
        if !decompress(&self.snapshot, self.len, &mut snapshot) {
            anyhow::bail!("a packed snapshot does not decompress");
        }
        Ok(VehicleRecord {
            drive: self.drive,
            last_seq: self.last_seq,
            snapshot: Some(snapshot),
            calibration: self.calibration,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::payload::{self, Body};

    /// The comma2k19 RAV4 segment's CAN frames and NMEA sentences, as text batches through
    /// wsnav-io's decoders (its `[can]` DBC mapping, its NMEA reader).
    #[test]
    fn candump_lines_and_nmea_sentences_are_decoded() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/comma2k19");
        let text = std::fs::read_to_string(dir.join("rav4.toml")).unwrap();
        let config = ServiceConfig::parse(&text, "rav4.toml", Some(&dir)).unwrap();
        let template = Template::new(&config).unwrap();
        let (mut v, opened) = template.open("rav4", None, 0).unwrap();
        assert_eq!(opened, Opened::Cold);
        let mut can = String::new();
        for l in std::fs::read_to_string(dir.join("raw_can_0aa_024.log")).unwrap().lines().take(200) {
            can.push_str(l);
            can.push_str("\nnot a frame\n");
        }
        let nmea = std::fs::read_to_string(dir.join("gnss_ublox.nmea"))
            .unwrap()
            .lines()
            .take(20)
            .collect::<Vec<_>>()
            .join("\n");
        let mut outs = Vec::new();
        let b = payload::decode(&payload::encode_text(1, 1, 0, 0, &can)).unwrap();
        assert!(matches!(b.body, Body::Candump(_)));
        let Applied::Applied { measurements, bad_lines } = v.apply(&b, &template, &mut outs).unwrap() else {
            panic!("applied")
        };
        assert!(measurements > 100, "{measurements} wheel and yaw-rate samples from 200 frames");
        assert_eq!(bad_lines, 200);
        let b = payload::decode(&payload::encode_text(2, 2, 0, 0, &nmea)).unwrap();
        let Applied::Applied { measurements, .. } = v.apply(&b, &template, &mut outs).unwrap() else {
            panic!("applied")
        };
        assert_eq!(measurements, 20, "a fix and a velocity from each of 10 epochs");
        assert_eq!(v.session.summary().refused_total(), 0);
        let junk = payload::decode(&payload::encode_text(1, 3, 0, 0, "nothing here\n")).unwrap();
        assert!(v.apply(&junk, &template, &mut outs).unwrap_err().0.contains("none of the candump lines"));
        assert_eq!(v.apply(&b, &template, &mut outs), Ok(Applied::Duplicate));
    }
}

#[cfg(test)]
mod memory {
    use std::mem::size_of;

    use wsnav_core::check::ConfigCheck;
    use wsnav_core::session::{Session, Summary};

    use super::Vehicle;

    /// What a vehicle holds in memory (x86_64; docs/service.md quotes these): printed by
    /// `cargo test -p wsnav-serve --release memory -- --nocapture`, bounded so that a change
    /// that grows it is seen.
    #[test]
    fn a_vehicle_s_memory() {
        let sizes = [
            ("Vehicle (unpacked, while a batch is applied)", size_of::<Vehicle>()),
            ("Packed (between batches; its snapshot on the heap, ~8 KiB)", size_of::<super::Packed>()),
            ("Session", size_of::<Session>()),
            ("ConfigCheck", size_of::<ConfigCheck>()),
            ("Summary (built on demand)", size_of::<Summary>()),
            ("FusedFilter", size_of::<wsnav_core::FusedFilter>()),
            ("GyroFilter", size_of::<wsnav_core::GyroFilter>()),
            ("WheelspeedFilter", size_of::<wsnav_core::WheelspeedFilter>()),
        ];
        for (what, bytes) in sizes {
            eprintln!("size_of {what}: {bytes} B");
        }
        assert!(size_of::<Session>() <= 20_000, "{sizes:?}");
    }
}

#[cfg(test)]
mod cost {
    use crate::config::ServiceConfig;
    use crate::payload;
    use crate::testkit::fleet;
    use crate::vehicle::{Out, PackBuffers, Template};

    /// What a batch costs the service (a second of 100 Hz wheels, 50 Hz gyro, 10 Hz GNSS), with
    /// the vehicle unpacked before it and packed after it as the service does: printed by
    /// `cargo test -p wsnav-serve --release --lib cost -- --nocapture` (docs/service.md); and the
    /// packed vehicle's estimates are those of one never packed, bit for bit.
    #[test]
    fn a_batch_s_cost_and_a_packed_vehicle_continues_exactly() {
        let config = ServiceConfig::parse(&fleet::config_toml_at("", 1.0), "x.toml", None).unwrap();
        let template = Template::new(&config).unwrap();
        let payloads = fleet::payloads(&fleet::batches_of(3, 60.0, 1_000_000_000));
        let (mut v, _) = template.open("car-00003", None, 0).unwrap();
        let (reference, _) = fleet::reference(&template, "car-00003", &payloads);
        let mut outs = Vec::new();
        let mut bufs = PackBuffers::default();
        let mut reuse = None;
        let (mut ta, mut tp, mut tu, mut held) = (0.0, 0.0, 0.0, 0);
        for p in &payloads {
            let b = payload::decode(p).unwrap();
            let t = std::time::Instant::now();
            v.apply(&b, &template, &mut outs).unwrap();
            ta += t.elapsed().as_secs_f64();
            let t = std::time::Instant::now();
            let packed = v.pack(&mut bufs, reuse.take()).unwrap();
            tp += t.elapsed().as_secs_f64();
            held = packed.held_bytes();
            let t = std::time::Instant::now();
            let (u, r) = template.unpack("car-00003", packed, &mut bufs).unwrap();
            (v, reuse) = (u, Some(r));
            tu += t.elapsed().as_secs_f64();
        }
        let n = payloads.len() as f64;
        eprintln!(
            "a batch: applied in {:.0} us, packed in {:.0} us, unpacked in {:.0} us; packed after 60 s: {held} B",
            ta / n * 1e6,
            tp / n * 1e6,
            tu / n * 1e6
        );
        let estimates: Vec<_> = outs
            .into_iter()
            .filter_map(|o| match o {
                Out::Estimate(e) => Some(e),
                Out::Event(_) => None,
            })
            .collect();
        assert_eq!(estimates.len(), reference.len());
        for (a, b) in estimates.iter().zip(&reference) {
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
    }
}
