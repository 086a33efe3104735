//! One module per command, each with `Args` (clap) and `run(ctx, args)`.

use std::io::IsTerminal;

pub mod demo;
pub mod fleet;
pub mod info;
pub mod run;
pub mod simulate;
pub mod sweep;

/// What every command gets besides its arguments.
#[derive(Clone, Copy, Debug)]
pub struct Context {
    /// Draw progress bars on stderr (stderr is a terminal).
    pub progress: bool,
}

impl Context {
    /// The context of this process.
    pub fn from_env() -> Self {
        Self { progress: std::io::stderr().is_terminal() }
    }
}

/// A usage or configuration error (exit code 2).
#[derive(Debug)]
pub struct UsageError(pub String);

impl core::fmt::Display for UsageError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// An input file that cannot be read or is corrupt (exit code 3).
#[derive(Debug)]
pub struct InputError(pub anyhow::Error);

impl core::fmt::Display for InputError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for InputError {}

/// A progress bar on stderr for the run's messages when `ctx.progress` and the run is long.
pub fn progress_bar(ctx: Context) -> Box<dyn wsnav_run::Progress> {
    #[derive(Debug)]
    struct Bar(Option<indicatif::ProgressBar>, bool);
    impl wsnav_run::Progress for Bar {
        fn start(&mut self, total: u64) {
            if !self.1 || total < 200_000 {
                return;
            }
            let bar = indicatif::ProgressBar::with_draw_target(
                Some(total),
                indicatif::ProgressDrawTarget::stderr(),
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} messages ({per_sec}, {eta})",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            self.0 = Some(bar);
        }
        fn update(&mut self, read: u64) {
            if let Some(b) = &self.0 {
                b.set_position(read);
            }
        }
        fn finish(&mut self) {
            if let Some(b) = &self.0 {
                b.finish_and_clear();
            }
        }
    }
    Box::new(Bar(None, ctx.progress))
}

/// `run`: one log, or a fleet (a directory, several logs, `--out-dir`).
pub fn run_or_fleet(ctx: Context, args: &run::Args) -> anyhow::Result<()> {
    if fleet::is_fleet(args) { fleet::run(ctx, args) } else { run::run(ctx, args) }
}
