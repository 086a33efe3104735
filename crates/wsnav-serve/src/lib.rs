//! wsnav as a telematics service (docs/service.md): vehicles publish batches of wheel, gyro and
//! GNSS samples (or candump lines, or NMEA sentences) on `wsnav/<vehicle>/in`; the service keeps
//! one [`wsnav_core::session::Session`] per vehicle, publishes its estimates on
//! `wsnav/<vehicle>/estimate` and its tyre events on `wsnav/<vehicle>/events`, and keeps every
//! vehicle's snapshot and calibration in a [`store::Store`] (SQLite), so that a restart, a deploy
//! or a `kill -9` loses neither a vehicle's calibration nor its place in the drive.
//!
//! - [`payload`]: the batch format and the JSON of estimates and events.
//! - [`vehicle`]: one vehicle's session, opened from its record, batches applied once each.
//! - [`store`]: the [`store::Store`] trait and [`store::SqliteStore`].
//! - [`service`]: the MQTT loop, the shards, the commits and acknowledgements.
//! - [`config`]: the `[service]` table beside the wsnav configuration.
//! - [`heap`]: the allocator's figures, for the health line.
//! - [`testkit`]: a mosquitto on a free 127.0.0.1 port and the service as a child process, for
//!   the tests and the load generator.

pub mod config;
pub mod heap;
pub mod payload;
pub mod service;
pub mod store;
pub mod testkit;
pub mod vehicle;
