//! Start positions from a CSV file: one robot per line as `x_mm,y_mm` or
//! `x_mm,y_mm,heading_rad` (heading 0 when left out), robots numbered in file order; an
//! optional `beacon,x_mm,y_mm` line places the localization beacon. Blank lines, lines
//! starting with `#` and a first line starting with a letter (a header) are skipped.
//!
//! Every robot must lie inside the arena and clear of the robots on earlier lines; anything
//! else is refused with the file and line it is on.

use super::arena::{Arena, Point};
use super::config::BODY_DIAMETER_MM;
use super::layout::{inside, Layout};
use super::motion::Pose;
use super::neighbors::PointGrid;
use std::path::{Path, PathBuf};

/// Why a positions file was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutFileError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line number (0: the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub what: String,
}

impl core::fmt::Display for LayoutFileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file.display(), self.what)
        } else {
            write!(f, "{}:{}: {}", self.file.display(), self.line, self.what)
        }
    }
}

impl std::error::Error for LayoutFileError {}

/// Largest positions file read: a million robots' lines.
pub const MAX_POSITIONS_FILE_BYTES: u64 = 64 << 20;

/// Reads `path` (format in the module docs) for `arena`; a FIFO or device is refused
/// without being opened.
pub fn read_layout_csv(path: &Path, arena: &Arena) -> Result<Layout, LayoutFileError> {
    let text = policy_files::io::read_input_text(path, MAX_POSITIONS_FILE_BYTES).map_err(|e| {
        LayoutFileError {
            file: path.to_path_buf(),
            line: 0,
            what: e.reason,
        }
    })?;
    parse_layout_csv(&text, path, arena)
}

/// Parses positions-file `text` (named `path` in errors) for `arena`.
pub fn parse_layout_csv(text: &str, path: &Path, arena: &Arena) -> Result<Layout, LayoutFileError> {
    let fail = |line: usize, what: String| LayoutFileError {
        file: path.to_path_buf(),
        line,
        what,
    };
    let mut robots: Vec<Pose> = Vec::new();
    let mut lines_of: Vec<usize> = Vec::new();
    let mut beacon = None;
    let mut grid = PointGrid::new(arena, BODY_DIAMETER_MM + 1.0, text.lines().count());
    let mut seen_data = false;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = trimmed.split(',').map(str::trim).collect();
        if fields[0].eq_ignore_ascii_case("beacon") {
            let [_, x, y] = fields[..] else {
                return Err(fail(
                    line,
                    format!("expected `beacon,x_mm,y_mm`, got `{trimmed}`"),
                ));
            };
            beacon = Some(point(x, y).ok_or_else(|| {
                fail(
                    line,
                    format!("the beacon's `{x},{y}` are not finite numbers"),
                )
            })?);
            seen_data = true;
            continue;
        }
        if !seen_data && fields[0].starts_with(|c: char| c.is_ascii_alphabetic()) {
            seen_data = true;
            continue;
        }
        seen_data = true;
        let (pos, heading) = match fields[..] {
            [x, y] => (point(x, y), Some(0.0)),
            [x, y, h] => (point(x, y), number(h)),
            _ => {
                return Err(fail(
                    line,
                    format!("expected `x_mm,y_mm[,heading_rad]`, got `{trimmed}`"),
                ))
            }
        };
        let (Some(pos), Some(heading)) = (pos, heading) else {
            return Err(fail(
                line,
                format!("`{trimmed}` holds a value that is not a finite number"),
            ));
        };
        if !inside(arena, pos) {
            return Err(fail(
                line,
                format!(
                    "robot at ({:.1}, {:.1}) mm is outside the {:.0} mm arena",
                    pos.x, pos.y, arena.side_mm
                ),
            ));
        }
        let mut clash = None;
        grid.around(pos, |j| {
            let other = robots[j as usize].pos;
            if clash.is_none() && arena.distance(pos, other) < BODY_DIAMETER_MM - 1e-6 {
                clash = Some(lines_of[j as usize]);
            }
        });
        if let Some(other) = clash {
            return Err(fail(
                line,
                format!("robot overlaps the robot on line {other}"),
            ));
        }
        grid.insert(robots.len() as u32, pos);
        robots.push(Pose { pos, heading });
        lines_of.push(line);
    }
    if robots.is_empty() {
        return Err(fail(0, "no robot positions in the file".into()));
    }
    Ok(Layout { robots, beacon })
}

fn number(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn point(x: &str, y: &str) -> Option<Point> {
    Some(Point::new(number(x)?, number(y)?))
}
