//! PNG figures: amplitude profiles along the cochlea, the RL displacement surface, and
//! pictures over time and place (cochleagrams, neurograms).
//!
//! Text needs a TrueType font, read at run time: `$CORTI_FONT` if set, else the first of the
//! usual system paths (DejaVu Sans, Liberation Sans, …). Debian/Ubuntu: `fonts-dejavu-core`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::{ReverseCoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

const FONT_CANDIDATES: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();

/// Registers a font as plotters' "sans-serif" once per process.
fn ensure_font() -> Result<()> {
    let r = FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = std::env::var_os("CORTI_FONT")
            .map(PathBuf::from)
            .into_iter()
            .chain(FONT_CANDIDATES.iter().map(PathBuf::from))
            .collect();
        for path in &candidates {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no usable TrueType font for figure text: set CORTI_FONT to a .ttf file or install one (Debian/Ubuntu: apt-get install fonts-dejavu-core); tried {}",
            candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        ))
    });
    r.clone().map_err(|e| anyhow!(e))
}

/// One curve of a line plot.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// Points (x, y) in plot units.
    pub points: Vec<(f64, f64)>,
    /// Dashed curves are drawn thinner.
    pub thin: bool,
}

/// A line plot with axes, units and a legend.
#[derive(Debug, Clone)]
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// x range.
    pub x_range: (f64, f64),
    /// y range.
    pub y_range: (f64, f64),
    /// Curves.
    pub curves: Vec<Curve>,
    /// Vertical marker lines (x, legend text).
    pub markers: Vec<(f64, String)>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A titled chart over `x` × `y` with labelled axes (and a grid if `grid`).
fn axes<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    title: &str,
    (x_label, y_label): (&str, &str),
    x: (f64, f64),
    y: (f64, f64),
    grid: bool,
) -> Result<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(|e| anyhow!("{e}"))?;
    let mut mesh = chart.configure_mesh();
    if !grid {
        mesh.disable_mesh();
    }
    mesh.x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(chart)
}

fn draw_lines(area: &DrawingArea<BitMapBackend<'_>, Shift>, plot: &LinePlot) -> Result<()> {
    let labels = (plot.x_label.as_str(), plot.y_label.as_str());
    let mut chart = axes(area, &plot.title, labels, plot.x_range, plot.y_range, true)?;
    for (k, c) in plot.curves.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let style = color.stroke_width(if c.thin { 1 } else { 2 });
        chart
            .draw_series(LineSeries::new(c.points.iter().copied(), style))
            .map_err(|e| anyhow!("{e}"))?
            .label(&c.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2)));
    }
    for (k, (x, label)) in plot.markers.iter().enumerate() {
        let color = PALETTE[(k + plot.curves.len()) % PALETTE.len()];
        let style = color.stroke_width(1);
        chart
            .draw_series(LineSeries::new([(*x, plot.y_range.0), (*x, plot.y_range.1)], style))
            .map_err(|e| anyhow!("{e}"))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// Writes `plot` as a PNG of `size` pixels.
pub fn line_plot(path: &Path, size: (u32, u32), plot: &LinePlot) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    draw_lines(&root, plot)?;
    root.present().map_err(|e| anyhow!("{e}")).with_context(|| format!("writing {}", path.display()))
}

/// A surface `value[row][col]` over x (columns) and y (rows), drawn as a colour map.
#[derive(Debug, Clone)]
pub struct Surface {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// x of the first and last column.
    pub x_range: (f64, f64),
    /// y of the first and last row.
    pub y_range: (f64, f64),
    /// Values, rows of equal length, normalised to [-1, 1].
    pub values: Vec<Vec<f64>>,
    /// Colour-bar label.
    pub value_label: String,
}

/// A diverging blue–white–red map of `v` in [-1, 1].
fn diverging(v: f64) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let (lo, hi) = ((33.0, 102.0, 172.0), (178.0, 24.0, 43.0));
    let (a, t) = if v < 0.0 { (lo, -v) } else { (hi, v) };
    let mix = |c: f64| (255.0 + (c - 255.0) * t).round() as u8;
    RGBColor(mix(a.0), mix(a.1), mix(a.2))
}

fn draw_surface(area: &DrawingArea<BitMapBackend<'_>, Shift>, s: &Surface) -> Result<()> {
    let rows = s.values.len();
    let cols = s.values.first().map_or(0, Vec::len);
    if rows < 2 || cols < 2 {
        bail!("a surface needs at least 2 × 2 values");
    }
    let (w, _) = area.dim_in_pixel();
    let (main, bar) = area.split_horizontally(w.saturating_sub(110));
    let chart = axes(&main, &s.title, (s.x_label.as_str(), s.y_label.as_str()), s.x_range, s.y_range, false)?;
    let plotting = chart.plotting_area();
    let (px, py) = plotting.get_pixel_range();
    let coord = chart.as_coord_spec().clone();
    let dx = (s.x_range.1 - s.x_range.0) / (cols - 1) as f64;
    let dy = (s.y_range.1 - s.y_range.0) / (rows - 1) as f64;
    for x in px.clone() {
        for y in py.clone() {
            if let Some((xv, yv)) = coord.reverse_translate((x, y)) {
                let c = (((xv - s.x_range.0) / dx).round().max(0.0) as usize).min(cols - 1);
                let r = (((yv - s.y_range.0) / dy).round().max(0.0) as usize).min(rows - 1);
                main.draw_pixel((x - main.get_base_pixel().0, y - main.get_base_pixel().1), &diverging(s.values[r][c]))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
    }
    colour_bar(&bar, (-1.0, 1.0), &s.value_label, |v| diverging(2.0 * v - 1.0))
}

/// A colour bar over `range` in `area`: `map` takes the position in [0, 1] along it.
fn colour_bar(area: &Area<'_>, range: (f64, f64), label: &str, map: impl Fn(f64) -> RGBColor) -> Result<()> {
    let mut cb = ChartBuilder::on(area)
        .margin_top(50)
        .margin_bottom(60)
        .margin_right(8)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, range.0..range.1)
        .map_err(|e| anyhow!("{e}"))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let steps = 200;
    let span = range.1 - range.0;
    cb.draw_series((0..steps).map(|k| {
        let v0 = range.0 + span * k as f64 / steps as f64;
        Rectangle::new([(0.0, v0), (1.0, v0 + span / steps as f64)], map((k as f64 + 0.5) / steps as f64).filled())
    }))
    .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Writes two panels, side by side or (`stacked`) one above the other, drawn by `draw`.
fn two_panels(
    path: &Path,
    size: (u32, u32),
    stacked: bool,
    draw: impl FnOnce(&Area<'_>, &Area<'_>) -> Result<()>,
) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let (a, b) = if stacked { root.split_vertically(size.1 / 2) } else { root.split_horizontally(size.0 / 2) };
    draw(&a, &b)?;
    root.present().map_err(|e| anyhow!("{e}")).with_context(|| format!("writing {}", path.display()))
}

/// Writes a line plot and a surface side by side.
pub fn line_and_surface(path: &Path, size: (u32, u32), left: &LinePlot, right: &Surface) -> Result<()> {
    two_panels(path, size, false, |a, b| {
        draw_lines(a, left)?;
        draw_surface(b, right)
    })
}

/// Writes two line plots one above the other.
pub fn two_line_plots(path: &Path, size: (u32, u32), top: &LinePlot, bottom: &LinePlot) -> Result<()> {
    two_panels(path, size, true, |a, b| {
        draw_lines(a, top)?;
        draw_lines(b, bottom)
    })
}

/// Writes one row per pair, a surface on the left and a line plot on the right, `row_height`
/// pixels each.
pub fn surface_and_line_rows(path: &Path, width: u32, row_height: u32, rows: &[(Surface, LinePlot)]) -> Result<()> {
    ensure_font()?;
    let n = rows.len().max(1);
    let root = BitMapBackend::new(path, (width, row_height * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    for (area, (surface, line)) in root.split_evenly((n, 1)).iter().zip(rows) {
        let (left, right) = area.split_horizontally(width * 3 / 5);
        draw_surface(&left, surface)?;
        draw_lines(&right, line)?;
    }
    root.present().map_err(|e| anyhow!("{e}")).with_context(|| format!("writing {}", path.display()))
}

/// Writes two surfaces one above the other.
pub fn two_surfaces(path: &Path, size: (u32, u32), top: &Surface, bottom: &Surface) -> Result<()> {
    two_panels(path, size, true, |a, b| {
        draw_surface(a, top)?;
        draw_surface(b, bottom)
    })
}

/// One panel of a picture over time (x) and place along the cochlea (y, the base at the top),
/// with the characteristic frequencies of the places marked on the right.
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// Title.
    pub title: String,
    /// Time of the first and last column, s.
    pub t_range_s: (f64, f64),
    /// Place of each row, mm from the base, increasing.
    pub rows_mm: Vec<f64>,
    /// Values `[row][column]`, in the units of `value_label`.
    pub values: Vec<Vec<f64>>,
    /// The values at the two ends of the colour map.
    pub value_range: (f64, f64),
    /// Colour-bar label with unit.
    pub value_label: String,
    /// Characteristic frequencies to mark: (place mm, label).
    pub cf_ticks: Vec<(f64, String)>,
}

/// Viridis (perceptually uniform, readable in grey and by most colour-blind readers) at
/// `v` in [0, 1], linear between nine of its points.
fn viridis(v: f64) -> RGBColor {
    const P: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let x = if v.is_finite() { v.clamp(0.0, 1.0) * 8.0 } else { 0.0 };
    let k = (x.floor() as usize).min(7);
    let t = x - k as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(mix(P[k].0, P[k + 1].0), mix(P[k].1, P[k + 1].1), mix(P[k].2, P[k + 1].2))
}

fn draw_heatmap(area: &Area<'_>, h: &Heatmap) -> Result<()> {
    let rows = h.values.len();
    let cols = h.values.first().map_or(0, Vec::len);
    if rows < 2 || cols < 1 || rows != h.rows_mm.len() {
        bail!("a picture needs at least 2 rows (one place each) and 1 column");
    }
    let (w, _) = area.dim_in_pixel();
    let (main, bar) = area.split_horizontally(w.saturating_sub(120));
    let (top, bottom) = (h.rows_mm[0], h.rows_mm[rows - 1]);
    let half_row = 0.5 * (bottom - top) / (rows - 1) as f64;
    let (t0, t1) = h.t_range_s;
    let mut chart = ChartBuilder::on(&main)
        .caption(&h.title, ("sans-serif", 20))
        .margin(12)
        .margin_right(70)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, (bottom + half_row)..(top - half_row))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("time (s)")
        .y_desc("place from the base (mm)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let plotting = chart.plotting_area();
    let (px, py) = plotting.get_pixel_range();
    let coord = chart.as_coord_spec().clone();
    let span = (h.value_range.1 - h.value_range.0).max(f64::MIN_POSITIVE);
    let dt = (t1 - t0) / cols as f64;
    let base = main.get_base_pixel();
    for y in py.clone() {
        // The row nearest this pixel's place (rows sorted by place).
        let Some((_, place)) = coord.reverse_translate((px.start, y)) else { continue };
        let r = h.rows_mm.partition_point(|&p| p < place).min(rows - 1);
        let r = if r > 0 && (place - h.rows_mm[r - 1]).abs() < (h.rows_mm[r] - place).abs() { r - 1 } else { r };
        for x in px.clone() {
            let Some((t, _)) = coord.reverse_translate((x, y)) else { continue };
            let c = (((t - t0) / dt).floor().max(0.0) as usize).min(cols - 1);
            let v = (h.values[r][c] - h.value_range.0) / span;
            main.draw_pixel((x - base.0, y - base.1), &viridis(v)).map_err(|e| anyhow!("{e}"))?;
        }
    }
    // The characteristic frequencies at their places, right of the plot.
    let style = ("sans-serif", 14).into_font().color(&BLACK);
    for (place, label) in &h.cf_ticks {
        if *place < top - half_row || *place > bottom + half_row {
            continue;
        }
        let (x, y) = coord.translate(&(t1, *place));
        main.draw(&PathElement::new(vec![(x - base.0, y - base.1), (x - base.0 + 5, y - base.1)], BLACK))
            .map_err(|e| anyhow!("{e}"))?;
        main.draw(&Text::new(label.clone(), (x - base.0 + 8, y - base.1 - 7), style.clone()))
            .map_err(|e| anyhow!("{e}"))?;
    }
    let (x, y) = coord.translate(&(t1, top - half_row));
    main.draw(&Text::new("CF (Hz)", (x - base.0 + 8, y - base.1 - 24), ("sans-serif", 15).into_font()))
        .map_err(|e| anyhow!("{e}"))?;
    colour_bar(&bar, h.value_range, &h.value_label, viridis)
}

/// Writes the panels one above the other as a PNG of `width` pixels, `panel_height` each.
pub fn heatmaps(path: &Path, width: u32, panel_height: u32, panels: &[Heatmap]) -> Result<()> {
    ensure_font()?;
    let n = panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, panel_height * n)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    for (area, panel) in root.split_evenly((n as usize, 1)).iter().zip(panels) {
        draw_heatmap(area, panel)?;
    }
    root.present().map_err(|e| anyhow!("{e}")).with_context(|| format!("writing {}", path.display()))
}
