//! Progress on stderr for long work: a bar on a terminal, and a plain line at a steady pace
//! otherwise (CI logs, `nohup`, a redirect), where a bar would be hidden and the log would
//! stay silent for minutes.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};
use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// At most one plain progress line per this long.
pub const LOG_INTERVAL: Duration = Duration::from_secs(10);

/// Whether stderr is a terminal (where indicatif draws its bars).
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// A progress bar of `len` steps drawn with `template` (an indicatif template): hidden unless
/// `show`; on a terminal the bar, otherwise plain lines ([`PlainLines`]) of the same template
/// without its bar and spinner.
pub fn bar(len: u64, template: &str, show: bool) -> anyhow::Result<ProgressBar> {
    if !show {
        return Ok(ProgressBar::hidden());
    }
    if stderr_is_terminal() {
        let bar = ProgressBar::new(len);
        bar.set_style(ProgressStyle::with_template(template)?);
        return Ok(bar);
    }
    let bar = ProgressBar::with_draw_target(
        Some(len),
        ProgressDrawTarget::term_like_with_hz(Box::new(PlainLines::stderr(LOG_INTERVAL)), 1),
    );
    bar.set_style(ProgressStyle::with_template(&plain_template(template))?);
    Ok(bar)
}

/// `template` without `{bar…}`, `{wide_bar…}` and `{spinner…}` placeholders.
pub fn plain_template(template: &str) -> String {
    let mut out = String::with_capacity(template.len());
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        let Some(close) = rest[open..].find('}') else {
            break;
        };
        let key = &rest[open + 1..open + close];
        out.push_str(&rest[..open]);
        let drawn = ["bar", "wide_bar", "spinner"]
            .iter()
            .any(|k| key == *k || key.starts_with(&format!("{k}:")));
        if !drawn {
            out.push_str(&rest[open..=open + close]);
        }
        rest = &rest[open + close + 1..];
    }
    out.push_str(rest);
    out.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// An indicatif terminal that writes each drawn line as a plain line, at most one per
/// `interval` (the first one at once), and ignores cursor movement and clearing.
pub struct PlainLines {
    out: Mutex<(Box<dyn Write + Send>, Option<Instant>)>,
    interval: Duration,
}

impl PlainLines {
    /// Plain lines on stderr.
    pub fn stderr(interval: Duration) -> Self {
        Self::new(Box::new(std::io::stderr()), interval)
    }

    /// Plain lines into `out`.
    pub fn new(out: Box<dyn Write + Send>, interval: Duration) -> Self {
        Self {
            out: Mutex::new((out, None)),
            interval,
        }
    }
}

impl std::fmt::Debug for PlainLines {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlainLines")
            .field("interval", &self.interval)
            .finish_non_exhaustive()
    }
}

impl TermLike for PlainLines {
    fn width(&self) -> u16 {
        200
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        let line = s.trim();
        if line.is_empty() {
            return Ok(());
        }
        let mut guard = self.out.lock().unwrap_or_else(|e| e.into_inner());
        let (out, last) = &mut *guard;
        if last.is_some_and(|t| t.elapsed() < self.interval) {
            return Ok(());
        }
        *last = Some(Instant::now());
        writeln!(out, "{line}")
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        let mut guard = self.out.lock().unwrap_or_else(|e| e.into_inner());
        guard.0.flush()
    }
}

/// `seconds` as `1h02m03s`, `4m05s` or `6s`.
pub fn duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, s) => format!("{h}h{m:02}m{s:02}s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_plain_template_drops_what_only_a_terminal_draws() {
        assert_eq!(
            plain_template("eval {bar:30} {pos}/{len} steps [{elapsed_precise}]"),
            "eval {pos}/{len} steps [{elapsed_precise}]"
        );
        assert_eq!(
            plain_template("  {spinner} {prefix} [{elapsed}] {wide_msg}"),
            "{prefix} [{elapsed}] {wide_msg}"
        );
    }

    #[test]
    fn plain_lines_are_throttled_and_never_blank() {
        let sink = Shared::default();
        let t = PlainLines::new(Box::new(sink.clone()), Duration::from_secs(3600));
        t.write_line("  first 1/10  ").unwrap();
        t.write_line("second 2/10").unwrap();
        t.clear_line().unwrap();
        let text = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert_eq!(text, "first 1/10\n");
        let every = PlainLines::new(Box::new(sink.clone()), Duration::ZERO);
        every.write_line("").unwrap();
        every.write_line("third").unwrap();
        let text = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert_eq!(text, "first 1/10\nthird\n");
    }

    #[test]
    fn durations_read_as_minutes_and_seconds() {
        assert_eq!(duration(6.4), "6s");
        assert_eq!(duration(72.0), "1m12s");
        assert_eq!(duration(3723.0), "1h02m03s");
    }
}
