//! `wsnav-serve --broker mqtt://127.0.0.1:1883 --store state.db [--config service.toml]`: the
//! service (docs/service.md). SIGTERM or Ctrl-C: every vehicle snapshotted, then exit 0.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use wsnav_serve::config::ServiceConfig;
use wsnav_serve::store::SqliteStore;

/// wsnav as a telematics service: one filter per vehicle over MQTT, state in SQLite.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// The MQTT broker (default: [service] broker, else mqtt://127.0.0.1:1883).
    #[arg(long)]
    broker: Option<String>,
    /// The SQLite state store (created if missing; default: [service] store, else state.db).
    #[arg(long)]
    store: Option<PathBuf>,
    /// The configuration: a wsnav config TOML with a [service] table (docs/service.md).
    #[arg(long)]
    config: Option<PathBuf>,
}

/// glibc's malloc gives each thread that allocates an arena of its own, up to 8 a core: freed
/// batches and estimates then sit apart in many arenas. Two arenas held the same load in ~14 KiB
/// a vehicle less at 1,000 vehicles when the runtime's threads changed with `block_in_place`
/// (docs/service.md; the store has its own thread since); mimalloc, tried instead, held twice
/// as much.
///
/// An operator's own bound (`MALLOC_ARENA_MAX`, or the `glibc.malloc.arena_max` tunable in
/// `GLIBC_TUNABLES`) is left as it is: `mallopt` would override it.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn bound_malloc_arenas() {
    let tunables = std::env::var("GLIBC_TUNABLES").unwrap_or_default();
    if std::env::var_os("MALLOC_ARENA_MAX").is_some() || tunables.contains("glibc.malloc.arena_max") {
        return;
    }
    // SAFETY: mallopt only sets a malloc parameter (glibc marks it MT-unsafe: it is called first
    // thing in main, before any thread).
    #[allow(unsafe_code)]
    let set = unsafe { libc::mallopt(libc::M_ARENA_MAX, 2) };
    if set == 0 {
        eprintln!("wsnav-serve: mallopt(M_ARENA_MAX, 2) refused: glibc's default arenas");
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn bound_malloc_arenas() {}

fn main() -> Result<()> {
    bound_malloc_arenas();
    let args = Args::parse();
    let mut config = match &args.config {
        Some(p) => ServiceConfig::load(p)?,
        None => ServiceConfig::default_config(),
    };
    if let Some(b) = args.broker {
        config.service.broker = b;
    }
    if let Some(s) = args.store {
        config.service.store = s;
    }
    let store = SqliteStore::open(&config.service.store)?;
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    runtime.block_on(async {
        let stop = async {
            let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                .expect("a SIGTERM handler");
            tokio::select! {
                _ = term.recv() => {}
                _ = tokio::signal::ctrl_c() => {}
            }
        };
        wsnav_serve::service::run(config, Box::new(store), stop).await
    })?;
    Ok(())
}
