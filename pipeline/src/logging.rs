//! Logging through `tracing`, the same in both commands: the level from -q/-v, else
//! `TORPA_LOG`, else `RUST_LOG`, else info; text (colours only on a terminal, never with
//! `NO_COLOR` or `TERM=dumb`) or JSON lines; and the outcome of a run as its last line.

use std::process::ExitCode;

use crate::exit;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// The options every command takes.
#[derive(clap::Args)]
pub struct GlobalOptions {
    /// Warnings and errors only.
    #[arg(short, long, global = true, conflicts_with = "verbose", help_heading = "Global options")]
    pub quiet: bool,
    /// More detail: -v debug, -vv trace. Without -q/-v the level comes from TORPA_LOG, else
    /// RUST_LOG (tracing's filter syntax, e.g. `torpa=debug`), else info.
    #[arg(short, long, global = true, action = clap::ArgAction::Count, help_heading = "Global options")]
    pub verbose: u8,
    /// Log format on standard error: `text` (colours only on a terminal, never with NO_COLOR
    /// or TERM=dumb) or `json` (one object a line, the outcome and errors too, for log
    /// collectors in a cluster).
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Text, help_heading = "Global options")]
    pub log_format: LogFormat,
}

impl GlobalOptions {
    /// The flags as given, to hand them on to another torpa command.
    pub fn args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if self.quiet {
            a.push("-q".to_string());
        }
        if self.verbose > 0 {
            a.push(format!("-{}", "v".repeat(self.verbose as usize)));
        }
        if self.log_format == LogFormat::Json {
            a.extend(["--log-format".to_string(), "json".to_string()]);
        }
        a
    }
}

/// The log filter: -q/-v when given, else TORPA_LOG, else RUST_LOG, else info. A filter that
/// does not parse is an error naming the variable, never a silent fallback.
pub fn log_filter(quiet: bool, verbose: u8) -> anyhow::Result<tracing_subscriber::EnvFilter> {
    use tracing_subscriber::EnvFilter;
    let level = match (quiet, verbose) {
        (true, _) => Some("warn"),
        (false, 0) => None,
        (false, 1) => Some("debug"),
        (false, _) => Some("trace"),
    };
    if let Some(level) = level {
        return Ok(EnvFilter::new(level));
    }
    for var in ["TORPA_LOG", "RUST_LOG"] {
        if let Some(value) = std::env::var_os(var) {
            let value = value.to_string_lossy();
            return EnvFilter::builder().parse(value.as_ref()).map_err(|e| {
                anyhow::anyhow!("{var}={value:?} is not a log filter ({e}): expected e.g. info, warn or torpa=debug")
            });
        }
    }
    Ok(EnvFilter::new("info"))
}

/// Whether progress bars may draw: not with `--log-format json`, whose standard error holds
/// JSON lines only (indicatif draws only on a terminal in any case).
static BARS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// A progress bar of `len` steps, hidden where the log format wants no bar.
pub fn progress_bar(len: u64) -> indicatif::ProgressBar {
    if BARS.load(std::sync::atomic::Ordering::Relaxed) {
        indicatif::ProgressBar::new(len)
    } else {
        indicatif::ProgressBar::hidden()
    }
}

pub fn init_logging(cli: &GlobalOptions) -> anyhow::Result<()> {
    BARS.store(cli.log_format == LogFormat::Text, std::sync::atomic::Ordering::Relaxed);
    use std::io::IsTerminal;
    let filter = log_filter(cli.quiet, cli.verbose)?;
    let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty())
        || std::env::var_os("TERM").is_some_and(|t| t == "dumb");
    let ansi = std::io::stderr().is_terminal() && !no_color;
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false);
    match cli.log_format {
        LogFormat::Text => builder.with_ansi(ansi).init(),
        LogFormat::Json => builder.json().with_ansi(false).init(),
    }
    Ok(())
}

/// A command's start: its command line parsed (--help and --version print and exit 0, a bad
/// invocation is an error, 1) and logging set up from its global options; or the exit.
pub fn start<C: clap::Parser>(global: impl Fn(&C) -> &GlobalOptions) -> Result<C, ExitCode> {
    let cli = C::try_parse().map_err(|e| {
        let code = if e.use_stderr() { exit::ERROR } else { exit::OK };
        let _ = e.print();
        ExitCode::from(code)
    })?;
    init_logging(global(&cli)).map_err(|e| {
        eprintln!("torpa: error: {e:#}");
        ExitCode::from(exit::ERROR)
    })?;
    Ok(cli)
}

/// The run's exit: its outcome logged (a JSON line in JSON, so that a collector reads only
/// JSON; else text) and its code.
pub fn finish(result: anyhow::Result<()>, format: LogFormat) -> ExitCode {
    let json = format == LogFormat::Json;
    let (code, message) = match &result {
        Ok(()) => (exit::OK, None),
        Err(e) if e.downcast_ref::<exit::PartialFailure>().is_some() => (exit::PARTIAL, Some(format!("{e:#}"))),
        Err(e) => (exit::ERROR, Some(format!("{e:#}"))),
    };
    match (&message, json) {
        (None, true) => tracing::info!(exit_code = code, "done"),
        (Some(m), true) => tracing::error!(exit_code = code, "{m}"),
        (Some(m), false) if code == exit::PARTIAL => eprintln!("torpa: {m}"),
        (Some(m), false) => eprintln!("torpa: error: {m}"),
        (None, false) => {}
    }
    ExitCode::from(code)
}
