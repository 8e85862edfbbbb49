//! One frame as a picture: the [`Scene`] a world driver fills in (square extent, robots,
//! edges, messages, target, text) and [`Scene::draw`], which paints it with plotters into an RGB buffer.
//!
//! Coordinates are the world's own (paper units or mm); the extent is a square `[lo, hi]²`.
//! On a torus every element is also drawn at its images shifted by `±side` on each axis, and
//! whatever falls outside the square is painted over, so bodies, circles and seam-crossing edges
//! show up wrapped on the opposite side.

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::sync::Once;

/// The font every text in a frame uses (registered with plotters' ab_glyph backend; bundled by
/// the `epaint_default_fonts` crate, so no system fonts are needed).
pub const FONT: &str = "sans-serif";

static FONT_ONCE: Once = Once::new();

/// Registers [`FONT`] with plotters (idempotent).
pub fn register_fonts() {
    FONT_ONCE.call_once(|| {
        // The bundled font is a valid TTF; if plotters ever rejected it, text would be left out
        // (a frame without labels), never a panic.
        let _ = register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

/// How a robot is coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tint {
    /// Graph task (the paper's green dots).
    Agent,
    /// Localization: has found the target (green).
    Found,
    /// Localization: has not found it yet (red).
    Searching,
    /// The robot's LED, kilolib's packed colour byte (`r | g << 2 | b << 4`, two bits each);
    /// drawn outlined, off as grey.
    Led(u8),
}

impl Tint {
    /// The fill colour.
    pub fn rgb(self) -> (u8, u8, u8) {
        match self {
            Tint::Agent | Tint::Found => (AGENT.0, AGENT.1, AGENT.2),
            Tint::Searching => (SEARCHING.0, SEARCHING.1, SEARCHING.2),
            Tint::Led(0) => LED_OFF,
            Tint::Led(p) => ((p & 3) * 85, (p >> 2 & 3) * 85, (p >> 4 & 3) * 85),
        }
    }
}

/// What happened to a message drawn as a [`Link`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LinkKind {
    /// The receiver's firmware accepted it (thin blue line).
    Delivered,
    /// The channel dropped it at the receiver (orange).
    Lost,
    /// A bit was flipped on the way, or the firmware rejected it (magenta).
    Corrupted,
}

/// A message from a sender to a receiver, drawn as a thin line between their centres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Sender's centre.
    pub from: (f64, f64),
    /// Receiver's centre (its nearest image on a torus).
    pub to: (f64, f64),
    /// What happened.
    pub kind: LinkKind,
}

/// A robot in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mark {
    /// Centre.
    pub pos: (f64, f64),
    /// Heading, radians (counter-clockwise from +x).
    pub heading: f64,
    /// Colour.
    pub tint: Tint,
}

/// Everything drawn in one frame, in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Lower bound of both axes.
    pub lo: f64,
    /// Upper bound of both axes.
    pub hi: f64,
    /// The world is a torus of side `hi - lo` (draw wrapped images).
    pub torus: bool,
    /// Draw walls around the extent (the Kilobot box).
    pub walls: bool,
    /// Axis unit, for the tick labels' caption.
    pub unit: &'static str,
    /// Communication radius (red circle around each robot).
    pub comm_radius: f64,
    /// Edge band (light green ring around each robot), graph task only.
    pub band: Option<(f64, f64)>,
    /// Body radius of a robot's dot.
    pub body_radius: f64,
    /// Length of the heading arrow from the centre.
    pub arrow_len: f64,
    /// Robots.
    pub robots: Vec<Mark>,
    /// Valid edges as segments (second end at the nearest image on a torus).
    pub edges: Vec<[(f64, f64); 2]>,
    /// Messages drawn as thin lines over the edges (trace replay; empty otherwise).
    pub links: Vec<Link>,
    /// The target (centre, radius).
    pub target: Option<((f64, f64), f64)>,
    /// First text line (what is shown).
    pub title: String,
    /// Second text line (step and counts).
    pub status: String,
    /// An optional third, smaller text line.
    pub note: Option<String>,
}

const BAND: RGBColor = RGBColor(120, 210, 120);
const COMM: RGBColor = RGBColor(220, 45, 45);
const AGENT: RGBColor = RGBColor(20, 150, 40);
const SEARCHING: RGBColor = RGBColor(215, 30, 30);
const TARGET: RGBColor = RGBColor(30, 80, 220);
const WALL: RGBColor = RGBColor(60, 60, 60);
const EDGE: RGBColor = BLACK;
const LED_OFF: (u8, u8, u8) = (185, 185, 185);
const OUTLINE: RGBColor = RGBColor(50, 50, 50);
const DELIVERED: RGBColor = RGBColor(30, 100, 235);
const LOST: RGBColor = RGBColor(245, 140, 0);
const CORRUPTED: RGBColor = RGBColor(205, 0, 205);

type Root<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
type DrawResult<'a> =
    Result<(), DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>>;

/// World to pixel coordinates. Done here rather than by the chart's coordinate system, which
/// clamps points outside its range onto the border (a wrapped image just outside the torus
/// would be drawn on the edge instead of being cut off).
#[derive(Debug, Clone, Copy)]
struct ToPixel {
    x0: i32,
    y0: i32,
    lo: f64,
    px_per_unit: f64,
}

impl ToPixel {
    fn at(&self, p: (f64, f64)) -> (i32, i32) {
        (
            self.x0 + ((p.0 - self.lo) * self.px_per_unit).round() as i32,
            self.y0 - ((p.1 - self.lo) * self.px_per_unit).round() as i32,
        )
    }

    fn len(&self, v: f64) -> f64 {
        v * self.px_per_unit
    }
}

/// Points of a circle as a closed polyline.
fn circle_points(c: (f64, f64), r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|k| {
            let a = core::f64::consts::TAU * k as f64 / n as f64;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

impl Scene {
    fn side(&self) -> f64 {
        self.hi - self.lo
    }

    /// Offsets at which an element centred at `c` with reach `r` is visible.
    fn images(&self, c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
        if !self.torus {
            return vec![(0.0, 0.0)];
        }
        let s = self.side();
        let mut out = Vec::with_capacity(4);
        for dx in [-s, 0.0, s] {
            for dy in [-s, 0.0, s] {
                let (x, y) = (c.0 + dx, c.1 + dy);
                if x + r >= self.lo && x - r <= self.hi && y + r >= self.lo && y - r <= self.hi {
                    out.push((dx, dy));
                }
            }
        }
        out
    }

    /// Paints the frame into `buf` (`size × size` RGB, row-major).
    ///
    /// # Panics
    /// If `buf` is not `3 × size²` bytes.
    pub fn draw(&self, buf: &mut [u8], size: u32) -> Result<(), String> {
        assert_eq!(buf.len(), 3 * size as usize * size as usize, "frame buffer");
        register_fonts();
        let err = |e: &dyn std::fmt::Display| format!("drawing failed: {e}");
        let root = BitMapBackend::with_buffer(buf, (size, size)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let s = size as f64;
        let title_px = (s / 30.0).max(7.0);
        let status_px = (s / 22.0).max(8.0);
        let note_px = (s / 36.0).max(7.0);
        let note_y = s * 0.012 + title_px * 1.25 + status_px * 1.2;
        let text_top = if self.note.is_some() {
            (note_y + note_px * 1.3).round() as u32
        } else {
            (s * 0.11).round() as u32
        };
        let label = (s * 0.085).round() as u32;
        let pad = (s * 0.02).round().max(2.0) as u32;
        // A square plotting area: equal vertical and horizontal extents.
        let plot = size.saturating_sub(text_top + label + pad).max(8);
        // Centre the square: what is left beside it is split between both sides.
        let spare = size.saturating_sub(label + plot);
        let left = spare / 2;
        let right = (spare - left).max(1);
        let mut chart = ChartBuilder::on(&root)
            .margin_top(text_top)
            .margin_bottom(pad)
            .margin_left(left)
            .margin_right(right)
            .x_label_area_size(label)
            .y_label_area_size(label)
            .build_cartesian_2d(self.lo..self.hi, self.lo..self.hi)
            .map_err(|e| err(&e))?;
        let ((px0, py0), (px1, py1)) = {
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            ((xr.start, yr.start), (xr.end, yr.end))
        };
        let to_px = ToPixel {
            x0: px0,
            y0: py1,
            lo: self.lo,
            px_per_unit: (px1 - px0) as f64 / self.side(),
        };
        let line = ((s / 400.0).round() as u32).max(1);
        self.draw_world(&root, to_px, line).map_err(|e| err(&e))?;
        // Clip: paint over everything that spilled out of the plotting area.
        for rect in [
            [(0, 0), (size as i32, py0)],
            [(0, py1), (size as i32, size as i32)],
            [(0, 0), (px0, size as i32)],
            [(px1, 0), (size as i32, size as i32)],
        ] {
            root.draw(&Rectangle::new(rect, WHITE.filled()))
                .map_err(|e| err(&e))?;
        }
        let tick = (s / 32.0).max(7.0);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_desc(self.unit)
            .label_style((FONT, tick))
            .axis_desc_style((FONT, tick))
            .draw()
            .map_err(|e| err(&e))?;
        if self.walls {
            let w = ((s / 160.0).round() as u32).max(2);
            root.draw(&Rectangle::new(
                [(px0, py0), (px1, py1)],
                WALL.stroke_width(w),
            ))
            .map_err(|e| err(&e))?;
        } else {
            root.draw(&Rectangle::new(
                [(px0, py0), (px1, py1)],
                RGBColor(170, 170, 170).stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        }
        let x = (left + label) as i32;
        root.draw(&Text::new(
            self.title.clone(),
            (x, (s * 0.012) as i32),
            (FONT, title_px).into_font().color(&RGBColor(40, 40, 40)),
        ))
        .map_err(|e| err(&e))?;
        root.draw(&Text::new(
            self.status.clone(),
            (x, (s * 0.012 + title_px * 1.25) as i32),
            (FONT, status_px).into_font().color(&BLACK),
        ))
        .map_err(|e| err(&e))?;
        if let Some(note) = &self.note {
            root.draw(&Text::new(
                note.clone(),
                (x, note_y as i32),
                (FONT, note_px).into_font().color(&RGBColor(70, 70, 70)),
            ))
            .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }

    fn draw_world<'a>(&self, area: &Root<'a>, px: ToPixel, line: u32) -> DrawResult<'a> {
        let reach = self
            .comm_radius
            .max(self.arrow_len)
            .max(self.band.map_or(0.0, |b| b.1));
        let shifted = |p: (f64, f64), d: (f64, f64)| px.at((p.0 + d.0, p.1 + d.1));
        // Edge band rings (translucent, so overlaps show): plotters' annulus, a circle stroked
        // as wide as the band. Then the communication circles.
        if let Some((inner, outer)) = self.band {
            let mid = px.len((inner + outer) / 2.0).round().max(1.0) as i32;
            let width = px.len(outer - inner).round().max(1.0) as u32;
            for m in &self.robots {
                for d in self.images(m.pos, reach) {
                    let c = shifted(m.pos, d);
                    area.draw(&Circle::new(c, mid, BAND.mix(0.3).stroke_width(width)))?;
                }
            }
        }
        for m in &self.robots {
            for d in self.images(m.pos, reach) {
                let ring = circle_points((m.pos.0 + d.0, m.pos.1 + d.1), self.comm_radius, 96);
                area.draw(&PathElement::new(
                    ring.into_iter().map(|p| px.at(p)).collect::<Vec<_>>(),
                    COMM.mix(0.8).stroke_width(line),
                ))?;
            }
        }
        if let Some((t, r)) = self.target {
            let radius = (px.len(r).round() as i32).max(3);
            for d in self.images(t, r) {
                area.draw(&Circle::new(shifted(t, d), radius, TARGET.filled()))?;
            }
        }
        // Bodies, then edges over them (centre to centre, so they show between 33 mm discs
        // that nearly touch), then heading arrows on top.
        let body = (px.len(self.body_radius).round() as i32).max(2);
        for m in &self.robots {
            let (r, g, b) = m.tint.rgb();
            let outlined = matches!(m.tint, Tint::Led(_));
            for d in self.images(m.pos, reach) {
                let c = shifted(m.pos, d);
                area.draw(&Circle::new(c, body, RGBColor(r, g, b).filled()))?;
                if outlined {
                    area.draw(&Circle::new(c, body, OUTLINE.stroke_width(line)))?;
                }
            }
        }
        for seg in &self.edges {
            let mid = ((seg[0].0 + seg[1].0) / 2.0, (seg[0].1 + seg[1].1) / 2.0);
            let half = ((seg[0].0 - seg[1].0).hypot(seg[0].1 - seg[1].1)) / 2.0;
            for d in self.images(mid, half) {
                let pts = vec![shifted(seg[0], d), shifted(seg[1], d)];
                area.draw(&PathElement::new(pts, EDGE.stroke_width(line + 1)))?;
            }
        }
        for l in &self.links {
            let colour = match l.kind {
                LinkKind::Delivered => DELIVERED.mix(0.75),
                LinkKind::Lost => LOST.mix(0.9),
                LinkKind::Corrupted => CORRUPTED.mix(0.9),
            };
            // Offset to the right of the direction of travel, so a message does not hide
            // under an edge and the two directions of a pair show side by side.
            let (dx, dy) = (l.to.0 - l.from.0, l.to.1 - l.from.1);
            let len = dx.hypot(dy).max(1e-9);
            let off = 2.0 * (line + 1) as f64 / px.px_per_unit;
            let (ox, oy) = (dy / len * off, -dx / len * off);
            let (a, b) = ((l.from.0 + ox, l.from.1 + oy), (l.to.0 + ox, l.to.1 + oy));
            let mid = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
            for d in self.images(mid, len / 2.0) {
                let pts = vec![shifted(a, d), shifted(b, d)];
                area.draw(&PathElement::new(pts, colour.stroke_width(line + 1)))?;
            }
        }
        for m in &self.robots {
            let (c, s) = (m.heading.cos(), m.heading.sin());
            let tip = (self.arrow_len * c, self.arrow_len * s);
            // Arrow head: a small triangle at the tip.
            let h = self.arrow_len * 0.35;
            let (bx, by) = (tip.0 - h * c, tip.1 - h * s);
            let (nx, ny) = (-s * h * 0.55, c * h * 0.55);
            let head = [tip, (bx + nx, by + ny), (bx - nx, by - ny)];
            for d in self.images(m.pos, reach) {
                let p = (m.pos.0 + d.0, m.pos.1 + d.1);
                area.draw(&PathElement::new(
                    vec![px.at(p), shifted(p, tip)],
                    BLACK.stroke_width(line + 1),
                ))?;
                area.draw(&Polygon::new(
                    head.iter().map(|&q| shifted(p, q)).collect::<Vec<_>>(),
                    BLACK.filled(),
                ))?;
            }
        }
        Ok(())
    }
}
