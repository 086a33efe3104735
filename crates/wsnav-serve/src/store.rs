//! The state store: each vehicle's snapshot, calibration and place in its stream, behind
//! [`Store`] so that another database (Postgres) can follow; [`SqliteStore`] is the embedded one.

use std::path::Path;

use anyhow::{Context, Result};

/// What the service keeps of a vehicle.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct VehicleRecord {
    /// The drive its snapshot belongs to.
    pub drive: u32,
    /// The last batch applied to the snapshot (batches up to it are skipped after a restart).
    pub last_seq: u64,
    /// The session's snapshot ([`wsnav_core::session::Session::snapshot`]); `None` once its drive
    /// has ended and only the calibration is kept.
    pub snapshot: Option<Vec<u8>>,
    /// The latest calibration ([`wsnav_core::Calibration::to_bytes`]): what the vehicle's next
    /// drive starts from (a warm start).
    pub calibration: Option<Vec<u8>>,
}

/// A store of vehicle records.
pub trait Store: Send {
    /// The record of `vehicle`, if there is one.
    fn load(&mut self, vehicle: &str) -> Result<Option<VehicleRecord>>;
    /// Writes `records` in one transaction (all of them or none); returns how many. An
    /// iterator, so that a thousand snapshots are not all in memory at once.
    fn save(&mut self, records: &mut dyn Iterator<Item = (String, VehicleRecord)>) -> Result<usize>;
    /// Every vehicle with a record.
    fn vehicles(&mut self) -> Result<Vec<String>>;
}

/// The SQLite store: one file, WAL journal, one row a vehicle.
#[derive(Debug)]
pub struct SqliteStore {
    conn: rusqlite::Connection,
}

impl SqliteStore {
    /// Opens (or creates) the store at `path`.
    pub fn open(path: &Path) -> Result<Self> {
        let conn = rusqlite::Connection::open(path)
            .with_context(|| format!("opening the store {}", path.display()))?;
        // WAL with synchronous=NORMAL: a committed transaction survives a crash of the process
        // (kill -9); one that was committed just before a power loss may be rolled back.
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        // A page cache of 256 KiB, not SQLite's 2 MiB: every write replaces a vehicle's whole row
        // (its ~10 KiB snapshot, in overflow pages written once), and the rows are read only when
        // a vehicle is opened; the operating system's file cache is there as well. ~2 KiB a
        // vehicle less resident at 1,000 vehicles (docs/service.md).
        conn.pragma_update(None, "cache_size", -256)?;
        conn.execute_batch(
            "CREATE TABLE IF NOT EXISTS vehicles (
                id TEXT PRIMARY KEY,
                drive INTEGER NOT NULL,
                last_seq INTEGER NOT NULL,
                snapshot BLOB,
                calibration BLOB,
                updated_unix_ms INTEGER NOT NULL
            )",
        )?;
        Ok(Self { conn })
    }
}

impl Store for SqliteStore {
    fn load(&mut self, vehicle: &str) -> Result<Option<VehicleRecord>> {
        let mut stmt = self
            .conn
            .prepare_cached("SELECT drive, last_seq, snapshot, calibration FROM vehicles WHERE id = ?1")?;
        let mut rows = stmt.query([vehicle])?;
        let Some(row) = rows.next()? else { return Ok(None) };
        Ok(Some(VehicleRecord {
            drive: row.get(0)?,
            last_seq: row.get::<_, i64>(1)? as u64,
            snapshot: row.get(2)?,
            calibration: row.get(3)?,
        }))
    }

    fn save(&mut self, records: &mut dyn Iterator<Item = (String, VehicleRecord)>) -> Result<usize> {
        let now_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as i64);
        let tx = self.conn.transaction()?;
        let mut n = 0;
        {
            let mut stmt = tx.prepare_cached(
                "INSERT INTO vehicles (id, drive, last_seq, snapshot, calibration, updated_unix_ms)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6)
                 ON CONFLICT(id) DO UPDATE SET drive = excluded.drive, last_seq = excluded.last_seq,
                   snapshot = excluded.snapshot, calibration = excluded.calibration,
                   updated_unix_ms = excluded.updated_unix_ms",
            )?;
            for (id, r) in records {
                n += 1;
                stmt.execute(rusqlite::params![
                    &id,
                    r.drive,
                    r.last_seq as i64,
                    r.snapshot.as_deref(),
                    r.calibration.as_deref(),
                    now_ms
                ])?;
            }
        }
        tx.commit()?;
        Ok(n)
    }

    fn vehicles(&mut self) -> Result<Vec<String>> {
        let mut stmt = self.conn.prepare("SELECT id FROM vehicles ORDER BY id")?;
        let ids = stmt.query_map([], |row| row.get(0))?.collect::<Result<Vec<String>, _>>()?;
        Ok(ids)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_and_update() {
        let dir = std::env::temp_dir().join(format!("wsnav-serve-store-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("state.db");
        let _ = std::fs::remove_file(&path);
        let mut s = SqliteStore::open(&path).unwrap();
        assert_eq!(s.load("a").unwrap(), None);
        let r = VehicleRecord { drive: 1, last_seq: 5, snapshot: Some(vec![1, 2, 3]), calibration: None };
        assert_eq!(s.save(&mut [("a".to_owned(), r.clone())].into_iter()).unwrap(), 1);
        assert_eq!(s.load("a").unwrap(), Some(r));
        let r2 = VehicleRecord { drive: 2, last_seq: 9, snapshot: None, calibration: Some(vec![4]) };
        s.save(&mut [("a".to_owned(), r2.clone()), ("b".to_owned(), VehicleRecord::default())].into_iter())
            .unwrap();
        drop(s);
        let mut s = SqliteStore::open(&path).unwrap();
        assert_eq!(s.load("a").unwrap(), Some(r2));
        assert_eq!(s.vehicles().unwrap(), vec!["a".to_owned(), "b".to_owned()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
