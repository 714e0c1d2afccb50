//! Static 3-D snapshots (PNG/SVG) of chosen frames, without a browser: the arm at a few
//! instants with its markers, as the publication's Figs. 4 and 5.
//!
//! The projection is orthographic (so the scale bar holds everywhere) from a camera at
//! azimuth/elevation about the vertical axis, as the page's; the tube is drawn as shaded
//! segments of its projected diameter, far to near (painter's algorithm), with `plotters`
//! on a pixel drawing area.

use std::path::{Path, PathBuf};
use std::sync::Once;

use fastrod_core::{Mat3, Vec3};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::ViewError;
use crate::scene::{LayerRole, Scene};
use crate::style::{Rgb, is_truth_like, layer_color};

/// The figures' font: `fastrod-io`'s DejaVu Sans (its licence is in
/// `crates/fastrod-io/assets/`), registered as `sans-serif` as `fastrod_io::plot` does.
static FONT: &[u8] = include_bytes!("../../fastrod-io/assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // the bundled font is a valid TrueType file; a failure would only lose the text
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// PNG or SVG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SnapshotFormat {
    /// A bitmap.
    Png,
    /// A vector drawing.
    Svg,
}

impl SnapshotFormat {
    /// The format a file name asks for (`.png`, `.svg`).
    #[must_use]
    pub fn of_path(path: &Path) -> Option<SnapshotFormat> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "png" => Some(SnapshotFormat::Png),
            "svg" => Some(SnapshotFormat::Svg),
            _ => None,
        }
    }
}

/// Options of [`write_snapshot`].
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotOptions {
    /// The frames drawn, overlaid. (default: first, middle, last)
    pub frames: Option<Vec<usize>>,
    /// Image size in pixels. (default: `(1200, 900)`)
    pub size: (u32, u32),
    /// Camera azimuth about the vertical axis ([`Scene::up_axis`]), from the first horizontal
    /// axis after it \[deg\].
    /// (default: `35`)
    pub azimuth: f64,
    /// Camera elevation above the horizontal plane \[deg\]. (default: `20`)
    pub elevation: f64,
    /// Draw the director frames of the measured markers. (default: `true`)
    pub marker_frames: bool,
}

impl Default for SnapshotOptions {
    fn default() -> Self {
        SnapshotOptions {
            frames: None,
            size: (1200, 900),
            azimuth: 35.0,
            elevation: 20.0,
            marker_frames: true,
        }
    }
}

/// An orthographic camera: screen axes `right`, `up` and the direction `back` towards the
/// viewer, all in world coordinates; `pixels` per metre about `centre`.
struct Camera {
    right: Vec3,
    up: Vec3,
    back: Vec3,
    centre: (f64, f64),
    origin: (f64, f64),
    pixels: f64,
}

impl Camera {
    /// Looking at the scene from azimuth `az` and elevation `el` about the vertical axis
    /// `v`; the horizontal axes `h1 = v+1`, `h2 = v+2` (mod 3) keep the frame right-handed.
    fn new(v: usize, az: f64, el: f64) -> Camera {
        let e = |i: usize| {
            let mut x = Vec3::ZERO;
            x[i % 3] = 1.0;
            x
        };
        let (h1, h2, up) = (e(v + 1), e(v + 2), e(v));
        let (az, el) = (az.to_radians(), el.to_radians());
        let back = (h1 * az.cos() + h2 * az.sin()) * el.cos() + up * el.sin();
        let right = up.cross(back).normalized();
        let up = back.cross(right);
        Camera {
            right,
            up,
            back,
            centre: (0.0, 0.0),
            origin: (0.0, 0.0),
            pixels: 1.0,
        }
    }

    /// Screen coordinates (x right, y up) in metres, and depth (larger is nearer).
    fn view(&self, p: Vec3) -> (f64, f64, f64) {
        (p.dot(self.right), p.dot(self.up), p.dot(self.back))
    }

    /// Scales and centres so that the points `pts` fill the rectangle `(x0, y0, w, h)`.
    fn fit(&mut self, pts: &[Vec3], rect: (f64, f64, f64, f64)) {
        let (mut lo, mut hi) = (
            (f64::INFINITY, f64::INFINITY),
            (f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for p in pts {
            let (x, y, _) = self.view(*p);
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        }
        let span = ((hi.0 - lo.0).max(1e-9), (hi.1 - lo.1).max(1e-9));
        self.pixels = (rect.2 / span.0).min(rect.3 / span.1);
        self.centre = (0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1));
        self.origin = (rect.0 + 0.5 * rect.2, rect.1 + 0.5 * rect.3);
    }

    /// Pixel coordinates (y down) and depth.
    fn pixel(&self, p: Vec3) -> (f64, f64, f64) {
        let (x, y, d) = self.view(p);
        (
            self.origin.0 + (x - self.centre.0) * self.pixels,
            self.origin.1 - (y - self.centre.1) * self.pixels,
            d,
        )
    }
}

fn ipt(p: (f64, f64)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// "1", "2", "5" times a power of ten, near `x`.
pub(crate) fn nice_step(x: f64) -> f64 {
    let e = x.log10().floor();
    let f = x / 10f64.powf(e);
    let m = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    m * 10f64.powf(e)
}

/// A length with its unit: `5 cm`, `2 mm`, `0.5 m`.
fn metres(x: f64) -> String {
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if x.abs() >= 1.0 {
        format!("{} m", trim(format!("{x:.3}")))
    } else if x.abs() >= 0.01 {
        format!("{} cm", trim(format!("{:.2}", x * 100.0)))
    } else {
        format!("{} mm", trim(format!("{:.3}", x * 1000.0)))
    }
}

/// A point in pixels.
type Px = (f64, f64);

/// One arm at one instant: its projected segments `(a, b, width)` in pixels.
struct ArmDrawing {
    segments: Vec<(Px, Px, f64)>,
    color: Rgb,
}

/// A measured marker: its pixel position and the tips of its frame's axes.
struct MarkerDrawing {
    at: (f64, f64),
    frame: Option<[(f64, f64); 3]>,
    color: Rgb,
}

/// Draws the frames of `scene` chosen by `opts` into `path` (PNG or SVG by its extension).
///
/// # Errors
/// [`ViewError::Option`] for another extension or a bad size, [`ViewError::NoLayers`],
/// [`ViewError::FrameOutOfRange`], [`ViewError::Draw`].
pub fn write_snapshot(
    scene: &Scene,
    path: &Path,
    opts: &SnapshotOptions,
) -> Result<PathBuf, ViewError> {
    let format = SnapshotFormat::of_path(path).ok_or_else(|| {
        ViewError::Option(format!(
            "`{}`: a snapshot is a .png or .svg file",
            path.display()
        ))
    })?;
    if opts.size.0 < 200 || opts.size.1 < 150 || opts.size.0 > 8000 || opts.size.1 > 8000 {
        return Err(ViewError::Option(format!(
            "snapshot size {}×{} px: use 200×150 to 8000×8000",
            opts.size.0, opts.size.1
        )));
    }
    if scene.layers().is_empty() {
        return Err(ViewError::NoLayers);
    }
    let t = scene.frames();
    let frames = opts.frames.clone().unwrap_or_else(|| {
        let mut f = vec![0, t / 2, t - 1];
        f.dedup();
        f
    });
    if frames.is_empty() {
        return Err(ViewError::Option(
            "no frames to draw: list some, e.g. --frames 0,10".into(),
        ));
    }
    scene.check_frames(&frames)?;
    register_font();
    let err = |e: String| ViewError::Draw {
        path: path.display().to_string(),
        message: e,
    };
    // drawn in memory, then written atomically (fastrod_io::atomic)
    let (w, h) = opts.size;
    match format {
        SnapshotFormat::Png => {
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, opts.size).into_drawing_area();
                draw(scene, &frames, opts, &root)
                    .and_then(|()| root.present().map_err(|e| e.to_string()))
                    .map_err(err)?;
            }
            fastrod_io::atomic::write_atomic(path, |f| {
                let mut encoder = png::Encoder::new(f, w, h);
                encoder.set_color(png::ColorType::Rgb);
                encoder.set_depth(png::BitDepth::Eight);
                let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
                writer
                    .write_image_data(&rgb)
                    .map_err(std::io::Error::other)?;
                writer.finish().map_err(std::io::Error::other)
            })?;
        }
        SnapshotFormat::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, opts.size).into_drawing_area();
                draw(scene, &frames, opts, &root)
                    .and_then(|()| root.present().map_err(|e| e.to_string()))
                    .map_err(err)?;
            }
            fastrod_io::atomic::write_bytes(path, text.as_bytes())?;
        }
    }
    Ok(path.to_path_buf())
}

fn draw<DB: DrawingBackend>(
    scene: &Scene,
    frames: &[usize],
    opts: &SnapshotOptions,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (w, h) = (f64::from(opts.size.0), f64::from(opts.size.1));
    root.fill(&WHITE).map_err(e)?;
    let v = scene.up_axis();
    let length = scene.length_scale();
    let (lo, hi) = scene.bounding_box();
    let (lo, hi) = (
        lo - Vec3::new(1.0, 1.0, 1.0) * 0.05 * length,
        hi + Vec3::new(1.0, 1.0, 1.0) * 0.05 * length,
    );
    let mut cam = Camera::new(v, opts.azimuth, opts.elevation);

    let floor = Floor::new(v, lo, hi);
    let mut corners = vec![
        floor.world(floor.a0, floor.b0, floor.floor),
        floor.world(floor.a1, floor.b1, floor.floor),
        floor.world(floor.a0, floor.b1, floor.floor),
        floor.world(floor.a1, floor.b0, floor.floor),
    ];
    for x in [lo[0], hi[0]] {
        for y in [lo[1], hi[1]] {
            for z in [lo[2], hi[2]] {
                corners.push(Vec3::new(x, y, z));
            }
        }
    }
    let top = 70.0;
    cam.fit(&corners, (50.0, top, w - 100.0, h - top - 70.0));

    // title
    let title_style = ("sans-serif", 26).into_font().color(&BLACK);
    root.draw(&Text::new(scene.title.clone(), (20, 18), title_style))
        .map_err(e)?;
    draw_floor(root, &cam, &floor)?;
    draw_base_axes(root, &cam, length)?;
    draw_arms(root, &cam, scene, frames, opts)?;
    draw_legend(root, &cam, scene, frames, opts, &floor)
}

/// The floor grid: across the vertical axis `v` (with `h1 = v+1`, `h2 = v+2` mod 3), at the
/// bottom of the box, in whole steps.
#[derive(Clone, Copy)]
struct Floor {
    v: usize,
    h1: usize,
    h2: usize,
    step: f64,
    a0: f64,
    a1: f64,
    b0: f64,
    b1: f64,
    floor: f64,
}

impl Floor {
    fn new(v: usize, lo: Vec3, hi: Vec3) -> Floor {
        let (h1, h2) = ((v + 1) % 3, (v + 2) % 3);
        let step = nice_step((hi[h1] - lo[h1]).max(hi[h2] - lo[h2]) / 6.0);
        let down = |x: f64| (x / step).floor() * step;
        let up = |x: f64| (x / step).ceil() * step;
        Floor {
            v,
            h1,
            h2,
            step,
            a0: down(lo[h1]),
            a1: up(hi[h1]),
            b0: down(lo[h2]),
            b1: up(hi[h2]),
            floor: lo[v],
        }
    }

    /// The point at `a` along `h1`, `b` along `h2`, `c` along `v`.
    fn world(&self, a: f64, b: f64, c: f64) -> Vec3 {
        let mut p = Vec3::ZERO;
        p[self.h1] = a;
        p[self.h2] = b;
        p[self.v] = c;
        p
    }
}

const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];
const AXIS_COLORS: [RGBColor; 3] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
];

/// The floor grid of `f`, labelled in metres, with the axis names.
fn draw_floor<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cam: &Camera,
    f: &Floor,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let Floor {
        step,
        a0,
        a1,
        b0,
        b1,
        floor,
        h1,
        h2,
        ..
    } = *f;
    let world = |a, b, c| f.world(a, b, c);
    // grid lines, labelled in metres along the far edges (every other line when there are
    // many; not at the shared corner), and the axis names beyond the labels
    let grid = RGBColor(205, 205, 205);
    let number = |v: f64| {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    };
    let (na, nb) = (
        ((a1 - a0) / step).round() as i64,
        ((b1 - b0) / step).round() as i64,
    );
    let every = if na.max(nb) > 8 { 2 } else { 1 };
    let centre = cam.pixel(world(0.5 * (a0 + a1), 0.5 * (b0 + b1), floor));
    let away = |q: (f64, f64, f64), by: f64| {
        let (dx, dy) = (q.0 - centre.0, q.1 - centre.1);
        let n = (dx * dx + dy * dy).sqrt().max(1e-9);
        (q.0 + dx / n * by, q.1 + dy / n * by)
    };
    let centred = |size: u32| {
        ("sans-serif", size)
            .into_font()
            .color(&RGBColor(90, 90, 90))
            .pos(Pos::new(HPos::Center, VPos::Center))
    };
    for (lines, first, other, along_a) in [(na, a0, (b0, b1), true), (nb, b0, (a0, a1), false)] {
        for i in 0..=lines {
            let v = first + i as f64 * step;
            let (p, q) = if along_a {
                (
                    cam.pixel(world(v, other.0, floor)),
                    cam.pixel(world(v, other.1, floor)),
                )
            } else {
                (
                    cam.pixel(world(other.0, v, floor)),
                    cam.pixel(world(other.1, v, floor)),
                )
            };
            root.draw(&PathElement::new(
                vec![ipt((p.0, p.1)), ipt((q.0, q.1))],
                grid.stroke_width(1),
            ))
            .map_err(e)?;
            if i % every == 0 && i < lines {
                root.draw(&Text::new(number(v), ipt(away(q, 16.0)), centred(13)))
                    .map_err(e)?;
            }
        }
        let mid = 0.5 * (first + first + lines as f64 * step);
        let edge = if along_a {
            cam.pixel(world(mid, other.1, floor))
        } else {
            cam.pixel(world(other.1, mid, floor))
        };
        let name = ["x", "y", "z"][if along_a { h1 } else { h2 }];
        root.draw(&Text::new(
            format!("{name} [m]"),
            ipt(away(edge, 46.0)),
            centred(15),
        ))
        .map_err(e)?;
    }

    Ok(())
}

/// The axes of the reference frame at its origin, `length` long.
fn draw_base_axes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cam: &Camera,
    length: f64,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    // base axes of the reference frame
    let axis_len = nice_step(0.25 * length);
    let o = cam.pixel(Vec3::ZERO);
    for a in 0..3 {
        let mut tip = Vec3::ZERO;
        tip[a] = axis_len;
        let p = cam.pixel(tip);
        root.draw(&PathElement::new(
            vec![ipt((o.0, o.1)), ipt((p.0, p.1))],
            AXIS_COLORS[a].stroke_width(3),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            AXIS_NAMES[a].to_string(),
            ipt((p.0 + 4.0, p.1 - 8.0)),
            ("sans-serif", 18).into_font().color(&AXIS_COLORS[a]),
        ))
        .map_err(e)?;
    }

    Ok(())
}

/// The arms and markers of `frames`, with the ground truth dashed on top and the instants
/// labelled at the tips.
fn draw_arms<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cam: &Camera,
    scene: &Scene,
    frames: &[usize],
    opts: &SnapshotOptions,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let length = scene.length_scale();
    // the arms, far to near (an arm rarely hides itself, so each is drawn whole), then
    // the markers on top: they sit on the centreline, inside the tube
    let mut arms: Vec<(f64, ArmDrawing)> = Vec::new();
    let mut markers: Vec<MarkerDrawing> = Vec::new();
    let mut dashed: Vec<(Vec<(f64, f64)>, Rgb)> = Vec::new();
    let mut tip_labels: Vec<((f64, f64), String, Rgb)> = Vec::new();
    let k_frames = frames.len();
    for (li, layer) in scene.layers().iter().enumerate() {
        let base_color = layer_color(scene, li);
        let truth = is_truth_like(scene, li);
        for (k, &f) in frames.iter().enumerate() {
            // earlier instants lighter, the last in the layer's own colour
            let fade = if k_frames > 1 {
                0.55 * (1.0 - k as f64 / (k_frames - 1) as f64)
            } else {
                0.0
            };
            let color = base_color.lighter(fade);
            if let Some(track) = &layer.arm {
                let p = &track.postures[f];
                let px: Vec<(f64, f64, f64)> = p.position.iter().map(|x| cam.pixel(*x)).collect();
                if truth {
                    dashed.push((px.iter().map(|q| (q.0, q.1)).collect(), color.darker(0.25)));
                } else {
                    let r = track.arm.element_radius();
                    let segments = (0..px.len() - 1)
                        .map(|j| {
                            (
                                (px[j].0, px[j].1),
                                (px[j + 1].0, px[j + 1].1),
                                (2.0 * r[j] * cam.pixels).max(2.0),
                            )
                        })
                        .collect();
                    let depth = px.iter().map(|q| q.2).sum::<f64>() / px.len() as f64;
                    arms.push((depth, ArmDrawing { segments, color }));
                    if layer.role == LayerRole::Estimate || scene.reference().is_none() {
                        let tip = px[px.len() - 1];
                        tip_labels.push((
                            (tip.0, tip.1),
                            format!("t = {:.2} s", scene.time()[f]),
                            color,
                        ));
                    }
                }
            }
            if let Some(m) = &layer.markers {
                let mf = &m.frames[f];
                for j in 0..mf.position.len() {
                    if !mf.valid[j] || !mf.position[j].is_finite() {
                        continue;
                    }
                    let at = cam.pixel(mf.position[j]);
                    let frame = opts.marker_frames.then(|| {
                        let r: &Mat3 = &mf.lab_from_material[j];
                        [0, 1, 2].map(|c| {
                            let q = cam.pixel(mf.position[j] + r.column(c) * (0.07 * length));
                            (q.0, q.1)
                        })
                    });
                    markers.push(MarkerDrawing {
                        at: (at.0, at.1),
                        frame,
                        color: base_color,
                    });
                }
            }
        }
    }
    arms.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, arm) in &arms {
        draw_arm(root, arm).map_err(e)?;
    }
    for m in &markers {
        if let Some(fr) = m.frame {
            for (c, q) in fr.iter().enumerate() {
                root.draw(&PathElement::new(
                    vec![ipt(m.at), ipt(*q)],
                    AXIS_COLORS[c].stroke_width(2),
                ))
                .map_err(e)?;
            }
        }
        root.draw(&Circle::new(ipt(m.at), 6, WHITE.filled()))
            .map_err(e)?;
        root.draw(&Circle::new(ipt(m.at), 6, rgb(m.color).stroke_width(2)))
            .map_err(e)?;
    }
    // ground truth on top, dashed, so that it shows where the estimate covers it
    for (pts, color) in &dashed {
        let pts: Vec<(i32, i32)> = pts.iter().map(|p| ipt(*p)).collect();
        root.draw(&DashedPathElement::new(
            pts,
            7,
            5,
            rgb(*color).stroke_width(2),
        ))
        .map_err(e)?;
    }
    for (at, text, color) in &tip_labels {
        root.draw(&Text::new(
            text.clone(),
            ipt((at.0 + 14.0, at.1 + 10.0)),
            ("sans-serif", 15)
                .into_font()
                .color(&rgb(color.darker(0.2))),
        ))
        .map_err(e)?;
    }

    Ok(())
}

/// The legend, the scale bar and a note of the projection, the floor and the frames.
fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cam: &Camera,
    scene: &Scene,
    frames: &[usize],
    opts: &SnapshotOptions,
    f: &Floor,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let length = scene.length_scale();
    let floor_label = format!(
        "floor {} = {}; grid {}",
        AXIS_NAMES[f.v],
        metres(f.floor),
        metres(f.step)
    );
    // legend, scale bar, floor note
    let mut y = 52;
    for (li, layer) in scene.layers().iter().enumerate() {
        let c = rgb(layer_color(scene, li));
        let what = if layer.role == LayerRole::Markers {
            root.draw(&Circle::new((30, y + 8), 6, c.stroke_width(2)))
                .map_err(e)?;
            ""
        } else if is_truth_like(scene, li) {
            root.draw(&DashedPathElement::new(
                vec![(20, y + 8), (42, y + 8)],
                5,
                3,
                c.stroke_width(2),
            ))
            .map_err(e)?;
            " (dashed)"
        } else {
            root.draw(&Rectangle::new([(20, y + 4), (42, y + 13)], c.filled()))
                .map_err(e)?;
            ""
        };
        root.draw(&Text::new(
            format!("{}{what}", layer.name),
            (50, y),
            ("sans-serif", 16).into_font().color(&BLACK),
        ))
        .map_err(e)?;
        y += 22;
    }
    let bar = nice_step(0.2 * length);
    let bar_px = (bar * cam.pixels).round() as i32;
    let (bx, by) = (30, opts.size.1 as i32 - 30);
    root.draw(&PathElement::new(
        vec![(bx, by), (bx + bar_px, by)],
        BLACK.stroke_width(3),
    ))
    .map_err(e)?;
    for x in [bx, bx + bar_px] {
        root.draw(&PathElement::new(
            vec![(x, by - 6), (x, by + 6)],
            BLACK.stroke_width(2),
        ))
        .map_err(e)?;
    }
    root.draw(&Text::new(
        metres(bar),
        (bx + bar_px / 2, by - 10),
        ("sans-serif", 15)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Bottom)),
    ))
    .map_err(e)?;
    root.draw(&Text::new(
        format!(
            "orthographic, azimuth {}°, elevation {}°; {floor_label}; frames {}",
            opts.azimuth,
            opts.elevation,
            frames
                .iter()
                .map(|f| f.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        (bx + bar_px + 30, by - 8),
        ("sans-serif", 14).into_font().color(&RGBColor(90, 90, 90)),
    ))
    .map_err(e)?;
    Ok(())
}

/// An arm as a shaded tube: three passes over its segments (a darker rim, the body, a
/// highlight towards the light at the upper left), each segment a quad with round joints.
fn draw_arm<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    arm: &ArmDrawing,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    // (offset towards the light, half width, colour) as fractions of the width
    let passes = [
        (0.0, 0.5, arm.color.darker(0.3)),
        (0.1, 0.36, arm.color),
        (0.2, 0.14, arm.color.lighter(0.45)),
    ];
    for (pass, (offset, half, c)) in passes.into_iter().enumerate() {
        for &(a, b, width) in &arm.segments {
            if pass == 2 && width < 6.0 {
                continue;
            }
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len = (dx * dx + dy * dy).sqrt();
            // unit normal on the lit side (up and left on screen)
            let (mut nx, mut ny) = if len > 1e-9 {
                (-dy / len, dx / len)
            } else {
                (0.0, -1.0)
            };
            if nx + ny > 0.0 {
                (nx, ny) = (-nx, -ny);
            }
            let (ox, oy) = (nx * offset * width, ny * offset * width);
            let (hx, hy) = (nx * half * width, ny * half * width);
            let quad = vec![
                ipt((a.0 + ox + hx, a.1 + oy + hy)),
                ipt((b.0 + ox + hx, b.1 + oy + hy)),
                ipt((b.0 + ox - hx, b.1 + oy - hy)),
                ipt((a.0 + ox - hx, a.1 + oy - hy)),
            ];
            root.draw(&Polygon::new(quad, rgb(c).filled()))?;
            let r = (half * width).round().max(1.0) as i32;
            root.draw(&Circle::new(ipt((b.0 + ox, b.1 + oy)), r, rgb(c).filled()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_and_lengths_read_well() {
        assert_eq!(nice_step(0.0288), 0.02);
        assert_eq!(nice_step(0.07), 0.05);
        assert_eq!(nice_step(0.9), 1.0);
        assert_eq!(metres(0.05), "5 cm");
        assert_eq!(metres(0.002), "2 mm");
        assert_eq!(metres(2.0), "2 m");
    }

    #[test]
    fn the_camera_frame_is_right_handed_with_the_vertical_up() {
        for v in 0..3 {
            let cam = Camera::new(v, 35.0, 20.0);
            let det = cam.right.cross(cam.up).dot(cam.back);
            assert!((det - 1.0).abs() < 1e-12);
            assert!(cam.up[v] > 0.9);
        }
        // from the +x side with z up, +y points to the right
        let cam = Camera::new(2, 0.0, 0.0);
        assert!((cam.right - Vec3::Y).norm() < 1e-12);
    }
}
